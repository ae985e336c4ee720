"""The view of a recording: ``exoframe view FILE.mcap [--port PORT]``.

The same scene and panels as the live view (:class:`~exoframe.view.scene.TeleopScene`,
:class:`~exoframe.view.panels.StatusPanels`, drawn from a :class:`~exoframe.view.frame.ViewFrame`), filled from a
:class:`~exoframe.view.playback.RecordedRun` instead of a running session, with a time slider and a play/pause
button. The slave is drawn from its recorded plugin (name and config, built but never started: no physics
client, no hardware) for its URDF, meshes and the recorded scene's obstacles; the exo from its parametric URDF
with the recorded arm lengths. No e-stop button: nothing runs. Loopback only.
"""

from __future__ import annotations

import sys
import threading
from pathlib import Path

from exoframe.view.frame import ViewFrame
from exoframe.view.live import DEFAULT_PORT, DEFAULT_RATE_HZ, LOOPBACK, check_port, check_view_rate, slave_obstacles
from exoframe.view.panels import PLOT_WINDOW_S
from exoframe.view.playback import RecordedRun

#: the label of the time slider and of the play/pause button (the browser test finds them by these)
SLIDER_LABEL = "time, s"
PLAY_LABEL = "play"
PAUSE_LABEL = "pause"


def recorded_slave(rec):
    """The recording's slave plugin, built from its recorded name, config, rate and scene but not started
    (its ``urdf_path``, ``joint_names`` and optional ``obstacle_boxes()`` are what the view needs)."""
    from exoframe import registry
    from exoframe.kinds.slave import SlaveContext
    from exoframe.recording.reader import RecordingError

    sess = rec.session
    info = sess.get("plugins", {}).get("slave")
    if not info:
        raise RecordingError(f"{rec.path}: the recording names no slave plugin")
    try:
        cls = registry.load_plugin("slaves", info["name"])
        cfg = registry.make_config("slaves", cls, info.get("config") or {}, source=f"{rec.path} (recorded)")
        slave = cls(cfg, SlaveContext(dt_s=1.0 / float(sess["rate_hz"]), scene=sess.get("scene")))
    except Exception as err:
        raise RecordingError(f"{rec.path}: cannot build the recorded slave {info['name']!r} for its model: "
                             + " ".join(f"{type(err).__name__}: {err}".split())) from err
    if list(slave.joint_names) != list(sess.get("slave_joints") or []):
        raise RecordingError(f"{rec.path}: the installed slave {info['name']!r} has joints {slave.joint_names}; "
                             f"the recording has {sess.get('slave_joints')}")
    return slave


class ReplayView:
    """A viser server showing a recording, with a time slider and play/pause. Use :meth:`start` / :meth:`stop`.

    Args:
        path: the recording (``run.mcap``); a bad file raises the reader's one-line
            :class:`~exoframe.recording.reader.RecordingError`.
        port: the TCP port, 0 for any free one.
        rate_hz: drawing rate while playing, Hz (playback runs at the recording's own speed).
    """

    def __init__(self, path: str | Path, port: int = DEFAULT_PORT, rate_hz: float = DEFAULT_RATE_HZ) -> None:
        from exoframe.recording.reader import Recording

        self.port = check_port(port)
        self.rate_hz = check_view_rate(rate_hz)
        self.recording = Recording(path)
        from exoframe.recording.model_check import check_model_joints

        check_model_joints(self.recording)  # one line naming a foreign joint and the file
        self.run = RecordedRun.from_recording(self.recording)
        self.slave = recorded_slave(self.recording)
        self.frame = ViewFrame(self.run.n_slave_joints)
        self.server = None
        self.token = ""
        self.playing = False
        self.frames_drawn = 0
        self._shown = -1
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        """The page's address with its token, on the port served (exoframe.view.access)."""
        from exoframe.view.access import view_url

        return view_url(LOOPBACK, self.server.get_port() if self.server is not None else self.port, self.token)

    def start(self) -> "ReplayView":
        """Serve the scene at the recording's first tick and start the playback thread (returns at once)."""
        from exoframe.view.panels import StatusPanels
        from exoframe.view.scene import TeleopScene

        run = self.run
        from exoframe.cli.quiet import library_banners_off
        from exoframe.view.access import new_token, start_viser

        library_banners_off()  # viser's URL panel and stop line
        self.token = new_token()
        self.server, self.gate = start_viser(LOOPBACK, self.port, self.token)  # token + Origin; a taken port: error
        s = self.slave
        self.scene = TeleopScene(self.server, s.urdf_path, s.joint_names, slave_obstacles(s))
        gui = self.server.gui
        step = float(run.t_s[1] - run.t_s[0]) if run.n > 1 else 1.0
        self.slider = gui.add_slider(SLIDER_LABEL, min=run.start_s, max=max(run.end_s, run.start_s + step),
                                     step=step, initial_value=run.start_s)
        self.play_button = gui.add_button(PLAY_LABEL, hint="play the recording from the slider's time")
        self.play_button.on_click(lambda _event: self.toggle())
        self.panels = StatusPanels(self.server, None, self.rate_hz)
        self._draw()
        self._thread = threading.Thread(target=self._loop, name="exoframe-replay-view", daemon=True)
        self._thread.start()
        return self

    def toggle(self) -> None:
        """Play from the slider's time (from the start when it stands at the end), or pause."""
        if not self.playing and self.run.index_at(float(self.slider.value)) == self.run.n - 1:
            self.slider.value = self.run.start_s
        self.playing = not self.playing
        self.play_button.label = PAUSE_LABEL if self.playing else PLAY_LABEL

    def _draw(self) -> None:
        i = self.run.index_at(float(self.slider.value))
        if i == self._shown:
            return
        self.run.fill(self.frame, i)
        self.scene.show(self.frame)
        self.panels.show(self.frame, plots=False)
        self.panels.show_window(*self.run.plot_window(i, PLOT_WINDOW_S))
        self._shown = i
        self.frames_drawn += 1

    def _loop(self) -> None:
        period = 1.0 / self.rate_hz
        errors = 0
        while not self._stop.wait(period):
            try:
                if self.playing:
                    t = float(self.slider.value) + period
                    if t >= self.run.end_s:
                        t = self.run.end_s
                        self.toggle()
                    self.slider.value = t
                self._draw()
            except Exception as err:  # a picture may fail; the server stays up
                errors += 1
                if errors == 1:
                    print(f"view: drawing failed ({type(err).__name__}: {err})", file=sys.stderr)

    def stop(self) -> None:
        """Stop the playback thread and the server."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self.server is not None:
            self.server.stop()
            self.server = None
