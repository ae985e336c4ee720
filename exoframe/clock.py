"""Injected clocks: :class:`SimClock` (exact dt per tick) and :class:`RealClock` (paced, sleep-then-spin).

Nothing in a station reads wall time directly; it asks the clock it was given. The clock also says how a tick's
compute is measured (:attr:`Clock.compute_ns`, :attr:`Clock.compute_basis`): on the real clock in wall time, since a
deadline is wall time; on the sim clock, by default, in the loop thread's CPU time, so that what the host or another
process (the motor simulator's, a browser) took of the core while the tick waited for it is not charged to the
tick: there a deadline miss means the stations' own work did not fit in the period.
"""

from __future__ import annotations

import math
import time

from exoframe.exceptions import ConfigError

#: default spin before each deadline, s: enough to absorb a sleep's wake-up overshoot here (50-100 µs)
DEFAULT_SPIN_S = 0.0005
#: how a tick's compute can be measured: ``"wall"`` (``time.perf_counter_ns``) or ``"cpu"`` (the calling thread's
#: CPU time, ``time.thread_time_ns``: excludes the time it was off the CPU, waiting, preempted or stolen)
COMPUTE_BASES = {"wall": time.perf_counter_ns, "cpu": time.thread_time_ns}


class Clock:
    """A tick source. ``now()`` is seconds since start; ``wait_next()`` blocks until the next tick is due."""

    dt_s: float
    paced: bool = False
    #: how the loop, the stations' stage timers and the simulated world's counters measure time, ns
    #: (:data:`COMPUTE_BASES`); one basis per run, so the world's time subtracts from the tick's like for like
    compute_basis: str = "wall"
    compute_ns = staticmethod(time.perf_counter_ns)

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
    """Simulated time: each :meth:`wait_next` advances by exactly ``dt_s``; never sleeps.

    ``compute_basis``: ``"cpu"`` (default: a tick's compute is the loop thread's CPU time, so a core taken by the
    host or another process is not counted; a tick that waits off the CPU, e.g. for a simulator process's reply,
    costs only what the waiting itself costs the thread) or ``"wall"`` (wall time, as the real clock; what the
    benchmark's replays use, whose per-tick minimum removes the host's share instead).
    """

    def __init__(self, dt_s: float, compute_basis: str = "cpu") -> None:
        if not dt_s > 0:
            raise ConfigError(f"dt_s must be > 0, got {dt_s}")
        if compute_basis not in COMPUTE_BASES:
            raise ConfigError(f"compute_basis {compute_basis!r} unknown; allowed: {', '.join(COMPUTE_BASES)}")
        self.dt_s = dt_s
        self.compute_basis = compute_basis
        self.compute_ns = COMPUTE_BASES[compute_basis]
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

    ``spin_s >= dt_s`` never sleeps (unless ``duty_max`` caps it): a busy wait, one core at 100 % for the whole
    run. On a virtual machine that is the steadier choice at 1 kHz: a vCPU that sleeps is idle, the host may run
    something else on its core, and the wake-up then comes late by up to a time slice (``exoframe bench``
    measures both).

    Deadlines are absolute (tick k is due at k*dt), so lateness never accumulates; a tick that starts more than
    ``dt_s`` late counts as a deadline miss and the schedule skips ahead rather than bursting to catch up.

    ``duty_max`` (set by the loop while its thread runs at real-time priority): the most of each period the
    thread may be on the CPU, tick and spin together; the spin is shortened to keep to it. Linux lets real-time
    threads have at most ``sched_rt_runtime_us`` / ``sched_rt_period_us`` (95 %) of a CPU per second and then
    takes the CPU away for the rest of the second (RT throttling, or the fair server of kernels >= 6.12): a
    loop that spins through all its idle time is stopped for up to 50 ms at a time, tens of deadlines at once.
    """

    paced = True

    def __init__(self, dt_s: float, spin_s: float = DEFAULT_SPIN_S, duty_max: float | None = None) -> None:
        if not dt_s > 0:
            raise ConfigError(f"dt_s must be > 0, got {dt_s}")
        if not (math.isfinite(spin_s) and spin_s >= 0):
            raise ConfigError(f"spin_s must be finite and >= 0 s (0: sleep only; >= dt_s: busy wait), got {spin_s}")
        self.dt_s = dt_s
        self.spin_s = spin_s
        self.duty_max = duty_max
        self._t0 = time.perf_counter()
        self._tick = 0
        self.misses = 0

    @property
    def duty_max(self) -> float | None:
        """The most of each period the loop's thread may spend on the CPU, in (0, 1], or None (no cap)."""
        return self._duty_max

    @duty_max.setter
    def duty_max(self, value: float | None) -> None:
        if value is not None and not (math.isfinite(value) and 0.0 < value <= 1.0):
            raise ConfigError(f"duty_max must be in (0, 1] (the share of a period on the CPU) or None, got {value}")
        self._duty_max = value
        # the most of a period on the CPU, tick and spin, s
        self._on_cpu_max_s = math.inf if value is None else value * self.dt_s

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
        # the duty cap: spin at most what is left of duty_max * dt after this period's start (the thread has
        # been on the CPU since then, ticking); the rest of the period it sleeps
        spin = min(self.spin_s, max(0.0, self._on_cpu_max_s - (self.dt_s - remaining)))
        if remaining > spin:  # (never true for a busy wait without a cap: spin_s >= dt_s)
            time.sleep(remaining - spin)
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


def make_clock(kind: str, rate_hz: float, spin_s: float = DEFAULT_SPIN_S, compute_basis: str | None = None) -> Clock:
    """``"sim"`` or ``"real"`` clock at ``rate_hz`` (``spin_s``: the real clock's spin, s; ``compute_basis``: the
    sim clock's, None for its default ``"cpu"``; the real clock's is always wall time); a clear error otherwise."""
    if not (rate_hz > 0 and rate_hz <= 10000):
        raise ConfigError(f"rate {rate_hz} Hz outside (0, 10000]")
    if kind == "sim":
        return SimClock(1.0 / rate_hz) if compute_basis is None else SimClock(1.0 / rate_hz, compute_basis)
    if kind == "real":
        if compute_basis not in (None, "wall"):
            raise ConfigError(f"the real clock measures compute in wall time (a deadline is wall time); "
                              f"compute_basis {compute_basis!r} is for the sim clock (allowed here: wall)")
        return RealClock(1.0 / rate_hz, spin_s)
    raise ConfigError(f"unknown clock {kind!r}; allowed: sim, real")


def place_side_process(pid: int) -> None:
    """Put child process ``pid`` (every thread of it) off the loop's CPU, on the side CPUs of the run's
    placement (``--loop-cpu`` / ``--side-cpus``); a no-op when the run places nothing. A plugin that spawns a
    process of its own (a simulator, a driver daemon) calls this right after the spawn."""
    from exoframe.runtime.placement import place_side_process as place

    place(pid)
