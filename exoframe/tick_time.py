"""Times printed to a tick's resolution (a fault at 5.453608296000084 s of a 500 Hz run is ``5.454``)."""

from __future__ import annotations

import math


def tick_decimals(rate_hz: float) -> int:
    """Decimals of a time in s that resolve one tick at ``rate_hz`` (500 Hz, 2 ms: 3; 1 kHz: 3; 2 kHz: 4)."""
    if not (rate_hz and math.isfinite(rate_hz) and rate_hz > 0):
        return 3
    return max(0, math.ceil(math.log10(rate_hz) - 1e-9))


def format_tick_time(t_s: float, rate_hz: float) -> str:
    """``t_s`` printed to one tick's resolution: 5.453608296000084 at 500 Hz -> ``5.454``."""
    return f"{t_s:.{tick_decimals(rate_hz)}f}"
