"""The live view's own process: the viser server, the scene and the drawing, away from the loop's interpreter.

:func:`serve` is the process's body, started by :class:`~exoframe.view.live.LiveView` as
``python -m exoframe.view.view_process SPEC_JSON`` (a fresh interpreter: never a fork of the loop's process
and its threads, never a re-import of the caller's main script); its block and pipes are inherited
descriptors named in the JSON. It builds the scene from the :class:`ViewSpec` it is given (the slave's URDF,
joints and obstacles; the exo from its parametric URDF), lowers its own priority, then at the drawing rate
copies the feed's block into a :class:`~exoframe.view.frame.ViewFrame`
(:class:`~exoframe.view.feed.FeedReader`) and draws it.

Its channels to the loop's process, each one way:

- ``estop``: the page's e-stop button sends :data:`ESTOP_MESSAGE`, once; with ``episode_buttons`` the episode
  buttons send their messages (:mod:`exoframe.view.episode_buttons`); nothing else is ever sent on it;
- ``status``: ``("ready", port)`` when the page is served (or ``("error", text)``), ``("done", frames, saved)``
  when it ends;
- ``control`` (from the loop's process): ``("stop", png_path_or_None)``. Its end of file (the loop's process
  is gone) also stops the view, so a view never outlives its run.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: the one message the view's process sends to the loop's process on its e-stop channel
ESTOP_MESSAGE = b"estop"
#: how long the last picture may take the browser to render and send, s (a software-rendered page on a busy
#: machine is slow)
RENDER_TIMEOUT_S = 25.0
#: how much the view's process lowers its priority (``os.nice``): the loop's process is served first
NICE_INCREMENT = 10


@dataclass(frozen=True)
class ViewSpec:
    """What the view's process builds its scene from (given once, at start).

    Attributes:
        slave_urdf: the slave robot's URDF file (meshes resolved relative to it).
        slave_joint_names: the slave's controlled joints, in the feed's ``q_r_rad`` order.
        obstacles: ``(centre_m, half_extents_m, rpy_rad)`` boxes in the slave base frame, plain floats.
        host, port: where the page is served (port 0: any free one).
        rate_hz: drawing rate, Hz.
        episode_buttons: also the episode loop's buttons (``run --episodes``).
    """

    slave_urdf: str
    slave_joint_names: tuple[str, ...]
    obstacles: tuple
    host: str
    port: int
    rate_hz: float
    episode_buttons: bool = False


def save_render(server, path: str | Path, width: int = 1280, height: int = 800,
                timeout_s: float = RENDER_TIMEOUT_S) -> bool:
    """Ask a connected browser for a picture of the scene and write it to ``path`` (PNG); False when no
    browser is connected or none answered within ``timeout_s``."""
    clients = list(server.get_clients().values())
    if not clients:
        return False
    import imageio.v3 as iio

    try:
        image = clients[0].get_render(height=height, width=width, transport_format="png", timeout=timeout_s)
    except Exception as err:  # a closed tab or a slow renderer: no picture, never an error of the run
        print(f"view: no picture from the browser ({type(err).__name__}: {err})", file=sys.stderr)
        return False
    rgb = image[..., :3]
    if image.shape[-1] == 4:  # transparent background: put it on white, as the page shows it
        a = image[..., 3:4].astype(np.float64) / 255.0
        rgb = (rgb * a + 255.0 * (1.0 - a)).astype(np.uint8)
    iio.imwrite(str(path), rgb)
    return True


def serve(spec: ViewSpec, raw, estop, status, control) -> None:
    """The view process's body: serve the page, draw the feed until told to stop (or the loop's process is
    gone), save the last picture when asked, report and leave."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the loop's: it stops the view when the run ends
    try:
        from exoframe.view.feed import FeedLayout, FeedReader
        from exoframe.view.frame import ViewFrame
        from exoframe.view.panels import StatusPanels
        from exoframe.view.scene import TeleopScene

        layout = FeedLayout(len(spec.slave_joint_names))
        reader = FeedReader(raw, layout)
        frame = ViewFrame(layout.n_slave_joints)
        from exoframe.cli.quiet import library_banners_off
        from exoframe.view.access import TOKEN_ENV, start_viser

        library_banners_off()  # viser's URL panel and stop line
        # gated: the session's token and the page's own Origin only, on exactly the port asked for
        server, _gate = start_viser(spec.host, spec.port, os.environ.pop(TOKEN_ENV, ""))
        scene = TeleopScene(server, spec.slave_urdf, spec.slave_joint_names, spec.obstacles)
        sent = threading.Event()

        def on_estop() -> None:  # viser's thread; the e-stop latches, so one message is enough
            if not sent.is_set():
                sent.set()
                try:
                    estop.send_bytes(ESTOP_MESSAGE)
                except OSError:  # the loop's process is gone
                    pass

        panels = StatusPanels(server, on_estop, spec.rate_hz)
        if spec.episode_buttons:
            from exoframe.view.episode_buttons import add_episode_buttons

            add_episode_buttons(server, estop)
    except Exception as err:
        status.send(("error", " ".join(f"{type(err).__name__}: {err}".split())))
        raise
    # loading the meshes ran at the caller's priority (the loop is not running yet); drawing runs below it
    start_nice = os.getpriority(os.PRIO_PROCESS, 0)
    try:
        os.nice(NICE_INCREMENT)
    except OSError:  # a platform without priorities: the view still runs
        pass
    status.send(("ready", int(server.get_port())))
    frames, errors, png = 0, 0, None
    period = 1.0 / spec.rate_hz

    def draw() -> None:
        nonlocal frames
        if reader.read(frame):
            with server.atomic():  # one picture, one wake-up of viser's event loop (not one per message)
                scene.show(frame)
                panels.show(frame, plots=frames % 2 == 0)  # plots at half the rate
            frames += 1

    while True:
        if control.poll(period):
            try:
                _, png = control.recv()
            except EOFError:  # the loop's process is gone: nothing to save it with
                png = None
            break
        try:
            if reader.published != reader.seq:  # something new was published
                draw()
        except Exception as err:  # a picture may fail; the session never does
            errors += 1
            if errors == 1:
                print(f"view: drawing failed ({type(err).__name__}: {err}); the session goes on", file=sys.stderr)
    saved = False
    try:
        try:  # the run is over: its last picture no longer competes with the loop (allowed to root only)
            os.setpriority(os.PRIO_PROCESS, 0, start_nice)
        except OSError:
            pass
        draw()  # how the session ended
        if png is not None:
            time.sleep(2.0 / spec.rate_hz)  # let the browser draw the last picture first
            saved = save_render(server, png)
    finally:
        try:
            status.send(("done", frames, saved))
        except OSError:
            pass
        server.stop()


def main(argv: list[str] | None = None) -> int:
    """``python -m exoframe.view.view_process SPEC_JSON``: map the inherited block, wrap the inherited pipes
    and :func:`serve` (:meth:`~exoframe.view.live.LiveView.start` writes the JSON)."""
    from multiprocessing.connection import Connection

    from exoframe.view.feed import FeedBlock

    args = json.loads((sys.argv[1:] if argv is None else argv)[0])
    sp = args["spec"]
    spec = ViewSpec(slave_urdf=sp["slave_urdf"], slave_joint_names=tuple(sp["slave_joint_names"]),
                    obstacles=tuple((tuple(c), tuple(h), tuple(r)) for c, h, r in sp["obstacles"]),
                    host=sp["host"], port=int(sp["port"]), rate_hz=float(sp["rate_hz"]),
                    episode_buttons=bool(sp.get("episode_buttons")))
    block = FeedBlock(args["feed_bytes"], fd=args["feed_fd"])
    serve(spec, block.buffer, Connection(args["estop_fd"], readable=False),
          Connection(args["status_fd"], readable=False), Connection(args["control_fd"], writable=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
