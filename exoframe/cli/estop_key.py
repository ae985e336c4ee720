"""A key in the running CLI as a software e-stop: space, 'e' or 's' latches the session's e-stop.

Only when stdin is a terminal: a background thread puts it in cbreak mode (no Enter needed), reads keys, and
restores the terminal settings on exit whatever happens.
"""

from __future__ import annotations

import os
import sys
import threading

ESTOP_KEYS = frozenset(" es")


class EstopKeyListener:
    """Calls ``trigger()`` when an e-stop key is pressed. Use as a context manager."""

    def __init__(self, trigger, stream=None) -> None:
        self.trigger = trigger
        self.stream = stream if stream is not None else sys.stdin
        self._old = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.enabled = False

    def __enter__(self) -> "EstopKeyListener":
        try:
            fd = self.stream.fileno()
            if not os.isatty(fd):
                return self
            import termios
            import tty

            self._old = termios.tcgetattr(fd)
            tty.setcbreak(fd)
        except (OSError, ValueError, ImportError, AttributeError):
            return self
        self.enabled = True
        self._thread = threading.Thread(target=self._loop, args=(fd,), name="estop-key", daemon=True)
        self._thread.start()
        return self

    def _loop(self, fd: int) -> None:
        import select

        while not self._stop.is_set():
            ready, _, _ = select.select([fd], [], [], 0.05)
            if ready:
                ch = os.read(fd, 1).decode(errors="ignore").lower()
                if ch in ESTOP_KEYS:
                    self.trigger()

    def __exit__(self, *exc) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        if self._old is not None:
            import termios

            termios.tcsetattr(self.stream.fileno(), termios.TCSADRAIN, self._old)
