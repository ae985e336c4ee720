"""The live view of a running in-process session: ``exoframe run --view [PORT]``.

Off the loop's interpreter: :class:`LiveView` starts the view's own process
(:mod:`exoframe.view.view_process`: the viser server, the scene and the drawing, at most :data:`MAX_RATE_HZ`
pictures a second, at a lower priority). The loop's process only publishes the latest state into a small
shared-memory block (:mod:`exoframe.view.feed`) after a tick's timed part, and never waits for the view. The
page's e-stop button comes back as one message on a pipe, which a thread blocked on it turns into the e-stop
callback the CLI gives (the same ``Estop.trigger`` path as the space bar, with source ``view``); with
``actions`` (``run --episodes``), the episode buttons' messages come back the same way; nothing else does.

Binding: 127.0.0.1 unless a host is given explicitly (``--view-host``, with a warning: the page shows the
session and can e-stop it). Viser has no authentication of its own: the page and its websocket need the
session's token and the websocket the page's own Origin (:mod:`exoframe.view.access`).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Callable

from exoframe.view.view_process import ESTOP_MESSAGE

#: the view's highest drawing rate, Hz
MAX_RATE_HZ = 30.0
#: the default drawing rate, Hz
DEFAULT_RATE_HZ = 25.0
#: the default port of ``--view``
DEFAULT_PORT = 8080
LOOPBACK = "127.0.0.1"
#: the picture of the scene saved with the run's report
VIEW_PNG = "view.png"
#: how long :meth:`LiveView.start` waits for the view's process to serve the page, s
START_TIMEOUT_S = 120.0
#: how long :meth:`LiveView.stop` waits for the view's process to save its picture and end, s (the browser's
#: render has :data:`~exoframe.view.view_process.RENDER_TIMEOUT_S`; then the PNG is written)
STOP_TIMEOUT_S = 60.0


def check_view_rate(rate_hz: float) -> float:
    """The drawing rate, checked: finite, > 0 and <= :data:`MAX_RATE_HZ` Hz."""
    if not (math.isfinite(rate_hz) and 0.0 < rate_hz <= MAX_RATE_HZ):
        raise ValueError(f"view rate must be > 0 and <= {MAX_RATE_HZ:g} Hz, got {rate_hz!r}")
    return float(rate_hz)


def check_port(port: int) -> int:
    """``--view PORT``: 0 (any free port) or 1..65535."""
    if not (isinstance(port, int) and 0 <= port <= 65535):
        raise ValueError(f"--view port must be 0 (any free port) or 1..65535, got {port!r}")
    return port


def slave_obstacles(slave) -> list:
    """The slave's scene obstacles as ``(centre_m, half_extents_m, rpy_rad)`` boxes, when the slave plugin
    says (an optional ``obstacle_boxes()`` method); else none."""
    boxes = getattr(slave, "obstacle_boxes", None)
    return list(boxes()) if callable(boxes) else []


#: how long the view's process may take to exit after its "done", s, before it is terminated
DONE_GRACE_S = 0.5


class LiveView:
    """The live view of ``session``, served and drawn by its own process. Use :meth:`start`, pass
    :meth:`after_tick` to the session's run, then :meth:`stop`.

    The loop's process only publishes the stations' latest state into the feed's shared-memory block
    (:class:`~exoframe.view.feed.FeedWriter`, after a tick's timed part, every few ticks) and keeps one thread
    blocked on the e-stop channel, which calls ``on_estop`` when the page's button is clicked. When the view's
    process dies, the run goes on (one warning).

    Args:
        session: an in-process :class:`~exoframe.runtime.session.Session` (built, not necessarily running).
        on_estop: what the page's e-stop button calls (the CLI's e-stop path, source ``view``), from the
            e-stop channel's thread.
        port: the TCP port, 0 for any free one (a taken port is an error naming it).
        host: the address to bind (default loopback).
        rate_hz: drawing rate, Hz (<= :data:`MAX_RATE_HZ`).
        start_timeout_s: how long :meth:`start` waits for the page to be served (loading meshes takes seconds).
    """

    def __init__(self, session, on_estop: Callable[[], None], port: int = DEFAULT_PORT, host: str = LOOPBACK,
                 rate_hz: float = DEFAULT_RATE_HZ, start_timeout_s: float = START_TIMEOUT_S,
                 actions: dict | None = None) -> None:
        from exoframe.view.feed import FeedBlock, FeedLayout, FeedWriter

        self.session = session
        self.on_estop = on_estop
        #: message -> callable for the episode buttons (:func:`~exoframe.view.episode_buttons.view_actions`)
        self.actions = dict(actions or {})
        self.port = check_port(port)
        self.host = host
        self.rate_hz = check_view_rate(rate_hz)
        self.start_timeout_s = float(start_timeout_s)
        layout = FeedLayout(session.slave.n)
        self.block = FeedBlock(layout.nbytes)
        self.writer = FeedWriter(session, self.block.buffer, layout)
        from exoframe.view.access import check_port_free, new_token

        check_port_free(host, self.port)  # a taken port is an error naming it, before anything starts
        #: the session's token: the page and its websocket need it (exoframe.view.access)
        self.token = new_token()
        self.process = None
        self.bound_port: int | None = None
        self.frames_drawn = 0
        self.saved = False
        self.estops_received = 0
        self._stopping = False
        self._warned = False
        self._estop_thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        """The page's address, with the session's token (:mod:`exoframe.view.access`), on the port served."""
        from exoframe.view.access import view_url

        return view_url(self.host, self.bound_port if self.bound_port is not None else self.port, self.token)

    @property
    def after_tick(self) -> Callable[[int, float], None]:
        """The loop's ``after_tick(i, t)``: publishes the latest state every few ticks."""
        return self.writer.after_tick

    def start(self) -> "LiveView":
        """Start the view's process and return once it serves the page (its first picture drawn from the
        state published now). Raises ``RuntimeError`` when it fails to start or takes longer than
        ``start_timeout_s``."""
        from multiprocessing.connection import Connection

        from exoframe.runtime.side_process import side_process_env

        slave = self.session.slave.slave
        obstacles = [[[float(x) for x in c], [float(x) for x in h], [float(x) for x in r]]
                     for c, h, r in slave_obstacles(slave)]
        self.writer.publish()
        estop_r, estop_w = os.pipe()
        status_r, status_w = os.pipe()
        control_r, control_w = os.pipe()
        spec = {"spec": {"slave_urdf": str(slave.urdf_path), "slave_joint_names": list(slave.joint_names),
                         "obstacles": obstacles, "host": self.host, "port": self.port, "rate_hz": self.rate_hz,
                         "episode_buttons": bool(self.actions)},
                "feed_fd": self.block.fd, "feed_bytes": self.block.nbytes, "estop_fd": estop_w,
                "status_fd": status_w, "control_fd": control_r}
        env = side_process_env()
        from exoframe.view.access import TOKEN_ENV

        env = {**env, TOKEN_ENV: self.token}
        try:
            self.process = subprocess.Popen([sys.executable, "-m", "exoframe.view.view_process", json.dumps(spec)],
                                            pass_fds=(self.block.fd, estop_w, status_w, control_r), env=env,
                                            stdin=subprocess.DEVNULL)
            from exoframe.runtime.placement import place_side_process

            place_side_process(self.process.pid)  # off the loop's CPU (exoframe.runtime.placement)
        finally:
            for fd in (estop_w, status_w, control_r):  # the child's ends: closed here, so its exit is an EOF
                os.close(fd)
        self._estop_r = Connection(estop_r, writable=False)
        self._status_r = Connection(status_r, writable=False)
        self._control_w = Connection(control_w, readable=False)
        msg = self._wait_status(self.start_timeout_s)
        if msg is None or msg[0] != "ready":
            why = f"it said: {msg[1]}" if msg is not None and msg[0] == "error" else (
                f"exit code {self.process.poll()}" if self.process.poll() is not None
                else f"no page after {self.start_timeout_s:g} s")
            self._end_process()
            if msg is not None and msg[0] == "error" and "is taken" in msg[1]:
                from exoframe.view.access import PortTaken

                raise PortTaken(msg[1].removeprefix("PortTaken: "))
            raise RuntimeError(f"view: the view's process did not start ({why})")
        self.bound_port = int(msg[1])
        self._estop_thread = threading.Thread(target=self._read_estop, name="exoframe-view-estop", daemon=True)
        self._estop_thread.start()
        return self

    def _wait_status(self, timeout_s: float):
        """The next status message, or None when the process ended or ``timeout_s`` passed first."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self._status_r.poll(0.1):
                try:
                    return self._status_r.recv()
                except (EOFError, OSError):
                    return None
            if self.process.poll() is not None and not self._status_r.poll(0):
                return None
        return None

    def _read_estop(self) -> None:
        """The e-stop channel's thread: blocked on the pipe; it acts on the e-stop and the episode buttons."""
        try:
            while True:
                msg = self._estop_r.recv_bytes(maxlength=64)
                if msg in self.actions:
                    self.actions[msg]()
                elif msg == ESTOP_MESSAGE:
                    self.estops_received += 1
                    try:
                        self.on_estop()
                    except Exception as err:  # say so loudly; the space bar and Ctrl-C still e-stop
                        print(f"view: the page's e-stop failed ({type(err).__name__}: {err}); use the space bar",
                              file=sys.stderr, flush=True)
        except (EOFError, OSError):  # the view's process ended (or the channel was closed at stop)
            pass
        if not self._stopping:
            try:
                code = self.process.wait(timeout=1.0)
            except subprocess.TimeoutExpired:
                code = None
            self._warn(f"view: the view's process ended (exit code {code}); the session goes on without a view")

    def _warn(self, text: str) -> None:
        if not self._warned:
            self._warned = True
            print(text, file=sys.stderr, flush=True)

    def stop(self, out_dir: str | Path | None = None) -> bool:
        """Publish the final state, stop the view's process (it draws one last picture and, when a browser is
        connected and ``out_dir`` given, saves it as ``out_dir/view.png``); returns whether it saved one."""
        if self.process is None:
            return False
        self._stopping = True
        self.writer.publish()  # how the session ended
        png = str(Path(out_dir) / VIEW_PNG) if out_dir is not None else None
        try:
            self._control_w.send(("stop", png))
        except OSError:  # already gone
            pass
        msg = self._wait_status(STOP_TIMEOUT_S)
        done = msg is not None and msg[0] == "done"
        if done:
            self.frames_drawn, self.saved = int(msg[1]), bool(msg[2])
        # once it said done (its last picture saved) nothing of it is still needed: its own exit (the server's
        # teardown, at its lower priority) took 2.7 s on a loaded machine, so it gets a short grace, then SIGTERM
        self._end_process(DONE_GRACE_S if done else 5.0)
        return self.saved

    def _end_process(self, grace_s: float = 5.0) -> None:
        p = self.process
        try:
            p.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            p.terminate()
            try:
                p.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for end in (self._estop_r, self._status_r, self._control_w):
            end.close()
        if self._estop_thread is not None:
            self._estop_thread.join(timeout=1.0)
        self.process = None
