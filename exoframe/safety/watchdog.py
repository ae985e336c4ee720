"""Deadline watchdog: expires when it has not been fed for longer than its timeout."""

from __future__ import annotations

import math


class Watchdog:
    """Expires when ``t_s - last_feed > timeout_s``. Not fed yet counts from :meth:`arm` (or never expires).

    Args:
        timeout_s: allowed silence, s (> 0).
    """

    __slots__ = ("timeout_s", "last_feed_s")

    def __init__(self, timeout_s: float) -> None:
        if not (timeout_s > 0 and math.isfinite(timeout_s)):
            raise ValueError(f"watchdog timeout must be a finite number > 0 s, got {timeout_s!r}")
        self.timeout_s = float(timeout_s)
        self.last_feed_s = math.nan

    def arm(self, t_s: float) -> None:
        """Start counting from ``t_s`` without a feed (e.g. at session start)."""
        self.last_feed_s = t_s

    def feed(self, t_s: float) -> None:
        """Something fresh arrived at ``t_s``."""
        self.last_feed_s = t_s

    def age_s(self, t_s: float) -> float:
        """Time since the last feed, s (NaN before the first feed / arm)."""
        return t_s - self.last_feed_s

    def expired(self, t_s: float) -> bool:
        """True when more than ``timeout_s`` passed since the last feed (False before arm/feed)."""
        return t_s - self.last_feed_s > self.timeout_s  # NaN compares False
