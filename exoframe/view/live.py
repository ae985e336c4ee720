"""The live view of a running in-process session: ``exoframe run --view [PORT]``.

Off the tick: :class:`LiveView` has its own thread that, at most :data:`MAX_RATE_HZ` times a second, copies
the stations' latest records into a :class:`~exoframe.view.frame.ViewFrame` (:class:`SessionReader`) and
draws it. The loop never calls the view and never waits for it; a read torn across two records only
affects one picture. The page's e-stop button calls the e-stop callback the CLI gives (the same
``Estop.trigger`` path as the space bar, with source ``view``).

Binding: 127.0.0.1 unless a host is given explicitly (``--view-host``, with a warning: the page shows the
session and can e-stop it, and viser has no authentication).
"""

from __future__ import annotations

import math
import sys
import threading
import time
from pathlib import Path
from typing import Callable

import numpy as np

from exoframe.view.frame import ViewFrame

#: the view's highest drawing rate, Hz
MAX_RATE_HZ = 30.0
#: the default drawing rate, Hz
DEFAULT_RATE_HZ = 25.0
#: the default port of ``--view``
DEFAULT_PORT = 8080
LOOPBACK = "127.0.0.1"
#: the picture of the scene saved with the run's report
VIEW_PNG = "view.png"
#: the interpreter's thread switch interval while the view runs, s (Python's default is 5 ms): the loop waits
#: at most about this long for the view's thread to hand back the GIL when it wakes for a tick
SWITCH_INTERVAL_S = 2e-4
#: ticks over which the tick-compute median of the panel is taken
TIMING_WINDOW_TICKS = 500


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


class SessionReader:
    """Copies an in-process session's latest records into a :class:`ViewFrame` (called off the tick)."""

    def __init__(self, session) -> None:
        self.session = session
        self.master, self.slave = session.master, session.slave
        self.stats = session.loop.stats

    def read(self, f: ViewFrame) -> None:
        """Fill ``f`` from the stations' current records (array copies; scalars read once)."""
        m, s, st, ses = self.master, self.slave, self.stats, self.session
        np.copyto(f.q_h_rad, m.state.q_rad)
        f.arm_lengths_mm[0], f.arm_lengths_mm[1] = m.exo.upper_arm_mm, m.exo.forearm_mm
        np.copyto(f.q_r_rad, s.state.q_rad)
        np.copyto(f.target_pos_m, s.result.target_pos_m)
        np.copyto(f.target_quat_xyzw, s.result.target_quat_xyzw)
        np.copyto(f.ee_r_pos_m, s.state.ee_pos_m)
        np.copyto(f.wrench_n, s.state.wrench_n)
        f.t_s = float(m.t)
        f.alpha = float(m.fout.alpha)
        f.engaged, f.holding = bool(m.engaged), bool(s.holding)
        faults = [x for log in (ses.faults_master, ses.faults_slave) if log.active for x in log.entries]
        f.fault_lines = tuple(f"{x.station} {x.source} {x.code}" for x in faults[-5:])
        f.estop_active, f.estop_source = bool(ses.estop.active), str(ses.estop.source)
        n = st.n
        if n:
            k = min(n, st.capacity, TIMING_WINDOW_TICKS)
            idx = (np.arange(n - k, n) % st.capacity)
            f.tick_compute_us = float(np.median(st.compute_us[idx]))
        f.deadline_misses, f.ticks = int(st.misses), int(n)


def slave_obstacles(slave) -> list:
    """The slave's scene obstacles as ``(centre_m, half_extents_m, rpy_rad)`` boxes, when the slave plugin
    says (an optional ``obstacle_boxes()`` method); else none."""
    boxes = getattr(slave, "obstacle_boxes", None)
    return list(boxes()) if callable(boxes) else []


class LiveView:
    """A viser server showing ``session`` live, drawn by its own thread. Use :meth:`start` / :meth:`stop`.

    Args:
        session: an in-process :class:`~exoframe.runtime.session.Session` (built, not necessarily running).
        on_estop: what the page's e-stop button calls (the CLI's e-stop path, source ``view``).
        port: the TCP port, 0 for any free one (viser takes the next free port when it is taken).
        host: the address to bind (default loopback).
        rate_hz: drawing rate, Hz (<= :data:`MAX_RATE_HZ`).
    """

    def __init__(self, session, on_estop: Callable[[], None], port: int = DEFAULT_PORT, host: str = LOOPBACK,
                 rate_hz: float = DEFAULT_RATE_HZ) -> None:
        self.session = session
        self.on_estop = on_estop
        self.port = check_port(port)
        self.host = host
        self.rate_hz = check_view_rate(rate_hz)
        self.reader = SessionReader(session)
        self.frame = ViewFrame(session.slave.n)
        self.server = None
        self.frames_drawn = 0
        self.draw_s_total = 0.0
        self.errors = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        """The page's address."""
        host = "127.0.0.1" if self.host in ("", "0.0.0.0") else self.host
        return f"http://{host}:{self.server.get_port() if self.server is not None else self.port}"

    def start(self) -> "LiveView":
        """Serve the scene and start drawing (returns at once)."""
        import viser

        from exoframe.view.panels import StatusPanels
        from exoframe.view.scene import TeleopScene

        self.server = viser.ViserServer(host=self.host, port=self.port, verbose=False)
        slave = self.session.slave.slave
        self.scene = TeleopScene(self.server, slave.urdf_path, slave.joint_names, slave_obstacles(slave))
        self.panels = StatusPanels(self.server, self._estop_clicked, self.rate_hz)
        self._draw()  # the first picture before any client connects
        self._old_switch_s = sys.getswitchinterval()
        sys.setswitchinterval(min(self._old_switch_s, SWITCH_INTERVAL_S))
        self._thread = threading.Thread(target=self._loop, name="exoframe-view", daemon=True)
        self._thread.start()
        return self

    def _estop_clicked(self) -> None:
        self.on_estop()

    def _draw(self) -> None:
        t0 = time.perf_counter()
        self.reader.read(self.frame)
        self.scene.show(self.frame)
        self.panels.show(self.frame, plots=self.frames_drawn % 2 == 0)  # plots at half the rate
        self.frames_drawn += 1
        self.draw_s_total += time.perf_counter() - t0

    def _loop(self) -> None:
        period = 1.0 / self.rate_hz
        nxt = time.perf_counter()
        while not self._stop.is_set():
            try:
                self._draw()
            except Exception as err:  # the picture may fail; the session never does
                self.errors += 1
                if self.errors == 1:
                    print(f"view: drawing failed ({type(err).__name__}: {err}); the session goes on",
                          file=sys.stderr)
            nxt += period
            delay = nxt - time.perf_counter()
            if delay < 0:  # fell behind: skip, never burst
                nxt = time.perf_counter()
                delay = 0.0
            self._stop.wait(delay)

    def save_render(self, path: str | Path, width: int = 1280, height: int = 800, timeout_s: float = 10.0) -> bool:
        """Ask a connected browser for a picture of the scene and write it to ``path`` (PNG); False when no
        browser is connected or none answered within ``timeout_s``."""
        if self.server is None:
            return False
        clients = list(self.server.get_clients().values())
        if not clients:
            return False
        import imageio.v3 as iio

        try:
            image = clients[0].get_render(height=height, width=width, transport_format="png", timeout=timeout_s)
        except Exception as err:  # a closed tab or a slow renderer: no picture, never an error of the run
            print(f"view: no picture from the browser ({type(err).__name__}: {err})", file=sys.stderr)
            return False
        rgb = image[..., :3] if image.shape[-1] == 4 else image
        if image.shape[-1] == 4:  # transparent background: put it on white, as the page shows it
            a = image[..., 3:4].astype(np.float64) / 255.0
            rgb = (rgb * a + 255.0 * (1.0 - a)).astype(np.uint8)
        iio.imwrite(str(path), rgb)
        return True

    def stop(self, out_dir: str | Path | None = None) -> bool:
        """Stop drawing, draw one last picture (how the session ended), save it as ``out_dir/view.png`` when a
        browser is connected (returns whether it did), then stop the server."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            sys.setswitchinterval(self._old_switch_s)
        saved = False
        if self.server is not None:
            try:
                self._draw()
            except Exception:
                self.errors += 1
            if out_dir is not None:
                time.sleep(2.0 / self.rate_hz)  # let the browser draw the last picture first
                saved = self.save_render(Path(out_dir) / VIEW_PNG)
            self.server.stop()
            self.server = None
        return saved
