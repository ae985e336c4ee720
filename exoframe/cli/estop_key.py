"""A key in the running CLI as a software e-stop: space, 'e' or 's' latches the session's e-stop; other keys can
be given actions (the episode loop's: arrows, Esc, letters; :mod:`exoframe.runtime.episodes`).

Only when stdin is a terminal: a background thread puts it in cbreak mode (no Enter needed), reads keys, and
restores the terminal settings on exit whatever happens.
"""

from __future__ import annotations

import os
import sys
import threading

ESTOP_KEYS = frozenset(" es")
#: the terminal's escape sequences of the named keys an action may be bound to
_SEQUENCES = {"\x1b[C": "right", "\x1b[D": "left", "\x1b[A": "up", "\x1b[B": "down",
              "\x1bOC": "right", "\x1bOD": "left"}


def key_names(data: str) -> list[str]:
    """The keys in one read of the terminal: arrows by name (``right``, ``left``, ``up``, ``down``), a lone
    Esc as ``esc``, other characters lower-cased."""
    out, i = [], 0
    while i < len(data):
        if data[i] == "\x1b":
            seq = data[i: i + 3]
            if seq in _SEQUENCES:
                out.append(_SEQUENCES[seq])
                i += 3
                continue
            out.append("esc")
        else:
            out.append(data[i].lower())
        i += 1
    return out


class EstopKeyListener:
    """Calls ``trigger()`` when an e-stop key is pressed, and ``actions[key]()`` for a key given an action (the
    e-stop keys cannot be rebound). Use as a context manager."""

    def __init__(self, trigger, stream=None, actions: dict | None = None) -> None:
        self.trigger = trigger
        self.actions = {k: f for k, f in (actions or {}).items() if k not in ESTOP_KEYS}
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
                for key in key_names(os.read(fd, 64).decode(errors="ignore")):
                    if key in ESTOP_KEYS:
                        self.trigger()
                    elif key in self.actions:
                        self.actions[key]()

    def __exit__(self, *exc) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        if self._old is not None:
            import termios

            termios.tcsetattr(self.stream.fileno(), termios.TCSADRAIN, self._old)
