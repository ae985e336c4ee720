"""Injected clocks: :class:`SimClock` (exact dt per tick) and :class:`RealClock` (paced, sleep-then-spin).

Nothing in a station reads wall time directly; it asks the clock it was given.
"""

from __future__ import annotations

import math
import time

from exoframe.exceptions import ConfigError

#: default spin before each deadline, s: enough to absorb a sleep's wake-up overshoot here (50-100 µs)
DEFAULT_SPIN_S = 0.0005


class Clock:
    """A tick source. ``now()`` is seconds since start; ``wait_next()`` blocks until the next tick is due."""

    dt_s: float
    paced: bool = False

    def start(self) -> None:
        """Mark t = 0."""

    def now(self) -> float:
        """Current time, s since :meth:`start`."""
        raise NotImplementedError

    def wait_next(self) -> float:
        """Wait for the next tick and return its lateness, s (how late the tick started vs its deadline)."""
        raise NotImplementedError

    @property
    def tick(self) -> int:
        """Index of the current tick."""
        raise NotImplementedError


class SimClock(Clock):
    """Simulated time: each :meth:`wait_next` advances by exactly ``dt_s``; never sleeps."""

    def __init__(self, dt_s: float) -> None:
        if not dt_s > 0:
            raise ConfigError(f"dt_s must be > 0, got {dt_s}")
        self.dt_s = dt_s
        self._tick = 0

    def start(self) -> None:
        """Mark t = 0 (tick 0)."""
        self._tick = 0

    def now(self) -> float:
        """Simulated time, s: tick index times ``dt_s``."""
        return self._tick * self.dt_s

    def wait_next(self) -> float:
        """Advance one tick without waiting; the lateness is always 0 s."""
        self._tick += 1
        return 0.0

    @property
    def tick(self) -> int:
        """Index of the current tick."""
        return self._tick


class RealClock(Clock):
    """Wall-clock pacing at 1/dt_s Hz with a hybrid wait: ``time.sleep`` until ``spin_s`` before the deadline,
    then busy-spin on ``perf_counter``. Plain sleeps overshoot by 50-100 µs here and miss 1 kHz deadlines.

    ``spin_s >= dt_s`` never sleeps: a busy wait, one core at 100 % for the whole run. On a virtual machine
    that is the steadier choice at 1 kHz: a vCPU that sleeps is idle, the host may run something else on
    its core, and the wake-up then comes late by up to a time slice (``exoframe bench`` measures both).

    Deadlines are absolute (tick k is due at k*dt), so lateness never accumulates; a tick that starts more than
    ``dt_s`` late counts as a deadline miss and the schedule skips ahead rather than bursting to catch up.
    """

    paced = True

    def __init__(self, dt_s: float, spin_s: float = DEFAULT_SPIN_S) -> None:
        if not dt_s > 0:
            raise ConfigError(f"dt_s must be > 0, got {dt_s}")
        if not (math.isfinite(spin_s) and spin_s >= 0):
            raise ConfigError(f"spin_s must be finite and >= 0 s (0: sleep only; >= dt_s: busy wait), got {spin_s}")
        self.dt_s = dt_s
        self.spin_s = spin_s
        self._t0 = time.perf_counter()
        self._tick = 0
        self.misses = 0

    def start(self) -> None:
        """Mark t = 0 at the current wall-clock time; reset the tick count and misses."""
        self._t0 = time.perf_counter()
        self._tick = 0
        self.misses = 0

    def now(self) -> float:
        """Wall-clock time, s since :meth:`start`."""
        return time.perf_counter() - self._t0

    def wait_next(self) -> float:
        """Wait for the next deadline (sleep, then spin) and return its lateness, s; skip ticks missed by over
        ``dt_s``."""
        self._tick += 1
        deadline = self._t0 + self._tick * self.dt_s
        remaining = deadline - time.perf_counter()
        if remaining > self.spin_s:  # (never true for a busy wait: spin_s >= dt_s)
            time.sleep(remaining - self.spin_s)
        while time.perf_counter() < deadline:
            pass
        lateness = time.perf_counter() - deadline
        if lateness > self.dt_s:
            self.misses += 1
            skipped = int(lateness / self.dt_s)
            self._tick += skipped  # resynchronise: no burst of back-to-back ticks
            lateness -= skipped * self.dt_s
        return lateness

    @property
    def tick(self) -> int:
        """Index of the current tick (advanced past skipped ticks)."""
        return self._tick

    @property
    def busy_wait(self) -> bool:
        """True when the clock never sleeps (``spin_s >= dt_s``)."""
        return self.spin_s >= self.dt_s


def make_clock(kind: str, rate_hz: float, spin_s: float = DEFAULT_SPIN_S) -> Clock:
    """``"sim"`` or ``"real"`` clock at ``rate_hz`` (``spin_s``: the real clock's spin, s); a clear error
    otherwise."""
    if not (rate_hz > 0 and rate_hz <= 10000):
        raise ConfigError(f"rate {rate_hz} Hz outside (0, 10000]")
    if kind == "sim":
        return SimClock(1.0 / rate_hz)
    if kind == "real":
        return RealClock(1.0 / rate_hz, spin_s)
    raise ConfigError(f"unknown clock {kind!r}; allowed: sim, real")
