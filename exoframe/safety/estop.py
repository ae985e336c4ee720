"""Latched emergency stop shared by the sources that can trigger it.

Sources: SIGINT/SIGTERM (:meth:`Estop.install_signal_handlers`), a key in the running CLI, an e-stop flag
received across the link (``FLAG_ESTOP``), a master's hardware e-stop (``MasterState.estop``). Once
triggered it stays active until :meth:`Estop.reset` is called explicitly; triggering again while active
keeps the first trigger's time and source.
"""

from __future__ import annotations

import math
import signal
from typing import Callable


class Estop:
    """A latched e-stop.

    Attributes:
        active: True from the first :meth:`trigger` until :meth:`reset`.
        source: what triggered it first (``"sigint"``, ``"key"``, ``"link"``, ``"hardware"``, ...).
        t_s: time of the first trigger, s (NaN when not active).
        count: number of trigger calls since the last reset.
    """

    __slots__ = ("active", "source", "t_s", "count", "on_trigger", "_old_handlers", "history")

    def __init__(self, on_trigger: Callable[[str, float], None] | None = None) -> None:
        self.active = False
        self.source = ""
        self.t_s = math.nan
        self.count = 0
        self.on_trigger = on_trigger
        self._old_handlers: dict = {}
        self.history: list[tuple[str, float, str]] = []  # (event, t_s, source/reason)

    def trigger(self, source: str, t_s: float = math.nan) -> bool:
        """Latch the e-stop; returns True if this call newly activated it. Safe to call from a signal handler."""
        self.count += 1
        if self.active:
            return False
        self.active = True
        self.source = source
        self.t_s = t_s
        self.history.append(("trigger", t_s, source))
        if self.on_trigger is not None:
            self.on_trigger(source, t_s)
        return True

    def reset(self, reason: str = "explicit reset", t_s: float = math.nan) -> None:
        """Unlatch (an explicit operator decision, recorded in ``history``)."""
        self.history.append(("reset", t_s, reason))
        self.active = False
        self.source = ""
        self.t_s = math.nan
        self.count = 0

    # ---------------------------------------------------------------------------------------------
    def install_signal_handlers(self, clock: Callable[[], float] | None = None,
                                signals: tuple = (signal.SIGINT, signal.SIGTERM)) -> None:
        """Make SIGINT/SIGTERM trigger the e-stop (source ``"sigint"``/``"sigterm"``) instead of killing.

        ``clock()`` gives the trigger time. Call from the main thread; :meth:`restore_signal_handlers`
        puts the previous handlers back.
        """
        def handler(signum, frame):  # noqa: ARG001
            name = signal.Signals(signum).name.lower()
            self.trigger(name, clock() if clock is not None else math.nan)

        for s in signals:
            self._old_handlers[s] = signal.signal(s, handler)

    def restore_signal_handlers(self) -> None:
        """Restore the handlers replaced by :meth:`install_signal_handlers`."""
        for s, h in self._old_handlers.items():
            signal.signal(s, h)
        self._old_handlers.clear()
