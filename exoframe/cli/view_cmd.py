"""``exoframe view FILE.mcap [--port PORT]``: a recording in the browser, with a time slider and play/pause.

The live view's scene (exo with its recorded arm lengths, slave, target, wrench arrow, the recorded scene's
obstacles) and panels, on http://127.0.0.1:PORT (loopback only) until Ctrl-C. A file that is not a readable
exoframe recording stops it with the reader's one-line error naming the file.
"""

from __future__ import annotations

import signal
import threading


def add_parser(subparsers) -> None:
    """Register ``exoframe view`` on ``subparsers``."""
    p = subparsers.add_parser("view", help="show a recording (run.mcap) in the browser: 3-D scene, time slider")
    p.add_argument("file", help="the recording (run.mcap)")
    p.add_argument("--port", type=int, default=8080,
                   help="serve on http://127.0.0.1:PORT (default 8080; 0: any free port, printed)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Serve the recording's view until interrupted (Ctrl-C: exit code 130)."""
    from exoframe.view.replay import ReplayView

    view = ReplayView(args.file, port=args.port)  # a bad file stops here, naming it
    # explicit handlers: a process started with SIGINT ignored (a shell's background job) still stops on
    # Ctrl-C / SIGINT, and SIGTERM stops it cleanly too. Installed before the URL is printed: a caller that
    # interrupts as soon as it reads it (the doc-test) otherwise raced them, and a KeyboardInterrupt raised
    # before them left the view's server threads running (the process hung until killed)
    stop = threading.Event()
    received: list[int] = []

    def on_signal(signum, frame):  # noqa: ARG001
        received.append(signum)
        stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        view.start()
        print(f"view: {view.url} ({view.run.n} ticks, {view.run.start_s:.3f}..{view.run.end_s:.3f} s; "
              "Ctrl-C ends)", flush=True)
        while not stop.wait(0.2):
            pass
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        view.stop()
    return 130 if received and received[0] == signal.SIGINT else 0
