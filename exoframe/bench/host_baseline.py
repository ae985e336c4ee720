"""What the machine alone does to a paced loop: an empty loop on the same clock and scheduling (cyclictest's idea).

A paced tick misses its deadline when its start lateness plus its compute exceed the period. The lateness is
the machine's: the kernel's wake-up, and on a virtual machine the hypervisor taking the virtual CPU away (a
descheduled vCPU shows as lateness or as compute that jumps to milliseconds; no guest code can prevent it).
:func:`host_baseline` runs the same :class:`~exoframe.clock.RealClock` wait with nothing in the tick, on the
loop thread's scheduling (:class:`~exoframe.runtime.realtime.RealtimeScheduling`), and keeps every period's
lateness. :func:`periods_lost` then counts the periods in which the machine alone started a tick so late that
a tick of a given compute could not have finished in time: the floor under any loop's deadline misses on this
machine at that moment, for a tick of the paced run's own compute and wall time (p50s), with the run of misses
a stall causes when the tick fills most of the period. ``exoframe bench`` runs it right before each paced run,
for as long, and reports that floor beside the run's misses.
"""

from __future__ import annotations

import numpy as np

from exoframe.clock import DEFAULT_SPIN_S, RealClock


def host_baseline(seconds: float, rate_hz: float = 1000.0, spin_s: float = DEFAULT_SPIN_S,
                  realtime: str = "auto", body=None) -> dict:
    """An empty paced loop for ``seconds`` at ``rate_hz`` with the clock's ``spin_s`` and the loop thread's
    ``realtime`` mode (as ``exoframe run --realtime``); ``body(i)``, when given, runs in tick ``i`` (tests).

    Returns ``{"seconds", "rate_hz", "ticks", "loop_policy", "lateness_us": {p50, p99, max}, "late_us"}``:
    ``late_us`` is every tick's start lateness against its own deadline, µs (an array; a wake-up more than a
    period late, after which the clock skips periods, is one tick at least a period late). The tick's own cost
    is nil here, so what is left is the wait.
    """
    from exoframe.runtime.realtime import RealtimeScheduling

    n = max(1, int(seconds * rate_hz))
    dt = 1.0 / rate_hz
    clock = RealClock(dt, spin_s)
    late = np.zeros(n)
    rt = RealtimeScheduling(realtime)
    info = rt.enter(clock)  # the loop's scheduling and duty cap
    try:
        clock.start()
        for i in range(n):
            due_s = (clock.tick + 1) * dt  # the lateness against this period's own deadline, also when the
            clock.wait_next()             # clock skips periods (it then reports the remainder)
            late[i] = (clock.now() - due_s) * 1e6
            if body is not None:
                body(i)
    finally:
        rt.exit()
    p50, p99 = np.percentile(late, [50, 99])
    return {"seconds": seconds, "rate_hz": rate_hz, "ticks": n, "loop_policy": info.get("policy", "normal"),
            "lateness_us": {"p50": float(p50), "p99": float(p99), "max": float(late.max())}, "late_us": late}


def periods_lost(late_us: np.ndarray, compute_us: float, period_us: float, wall_us: float | None = None) -> int:
    """Ticks of an empty loop's ``late_us`` in which a tick of ``compute_us`` would have missed its deadline
    (lateness + compute > period, the loop's own rule).

    ``wall_us`` (>= ``compute_us``): the tick's whole wall time, with the simulated world the loop times apart.
    A tick that ends past the next deadline makes the next one start late by the excess, so one stall costs a
    loop whose tick fills most of the period several misses in a row: the next tick's lateness is the larger
    of the machine's and the carried excess, and after a lateness of over a period the clock skips ahead
    (:class:`~exoframe.clock.RealClock`), keeping only the remainder. Without it, each tick is on its own.
    """
    late = np.asarray(late_us, dtype=float)
    if wall_us is None:
        return int((late + compute_us > period_us).sum())
    lost, carry = 0, 0.0
    for x in late.tolist():
        start = max(x, carry)
        if start > period_us:
            start %= period_us
        if start + compute_us > period_us:
            lost += 1
        carry = start + wall_us - period_us
    return lost


def summarise(base: dict, compute_p50_us: float, wall_p50_us: float | None = None) -> dict:
    """The JSON-ready part of :func:`host_baseline`'s result with the floor for a tick of ``compute_p50_us``
    (and ``wall_p50_us`` of wall time with the world, see :func:`periods_lost`): ``periods_lost`` and its
    ``fraction``."""
    lost = periods_lost(base["late_us"], compute_p50_us, 1e6 / base["rate_hz"], wall_p50_us)
    out = {k: v for k, v in base.items() if k != "late_us"}
    out.update(compute_us=float(compute_p50_us), wall_us=None if wall_p50_us is None else float(wall_p50_us),
               periods_lost=lost, fraction=lost / base["ticks"])
    return out
