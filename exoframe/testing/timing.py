"""Timing helpers for a plugin's ``exoframe bench`` entry: one timing loop and one set of statistics for all.

    from exoframe.testing import time_slave_ticks

    def bench_my_slave(n):
        s = MySlave(MySlave.Config(), SlaveContext(dt_s=0.002))
        s.start()
        try:
            return time_slave_ticks(s, n)
        finally:
            s.close()

A benchmark reports numbers (medians and p99 in µs), it never asserts them; these helpers are not tests.
"""

from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

from exoframe.kinds.slave import SlaveRobot, SlaveState

__all__ = ["time_calls", "time_slave_ticks", "timing_stats"]


def timing_stats(samples_ns) -> dict:
    """``{"p50_us", "p99_us", "n"}`` of per-call durations given in ns."""
    a = np.asarray(samples_ns, dtype=float) / 1e3
    return {"p50_us": float(np.percentile(a, 50)), "p99_us": float(np.percentile(a, 99)), "n": int(a.size)}


def time_calls(call: Callable[[], object], n: int) -> dict:
    """:func:`timing_stats` of ``n`` calls of ``call()``, each timed on its own (``perf_counter_ns``)."""
    ns = time.perf_counter_ns
    samples = [0] * n
    for i in range(n):
        t0 = ns()
        call()
        samples[i] = ns() - t0
    return timing_stats(samples)


def time_slave_ticks(slave: SlaveRobot, n: int, dt_s: float | None = None, amplitude_rad: float = 0.1,
                     frequency_hz: float = 0.5) -> dict:
    """The per-tick cost of a started slave: ``n`` ticks of ``command`` + ``step`` + ``read``, following a
    joint sinusoid (``amplitude_rad`` on every joint at ``frequency_hz``, from the start posture, in free
    space).

    Args:
        slave: a started slave.
        n: ticks.
        dt_s: the tick period, s (None: the slave's context's).
        amplitude_rad: the sinusoid's amplitude, rad.
        frequency_hz: its frequency, Hz.

    Returns:
        ``{"tick": stats}``; for a slave in impedance mode (an ``impedance_drive`` attribute that is not None:
        an :class:`exoframe.slave_control.ImpedanceDrive`) also ``"torque_compute"`` (the drive's measurement
        and law, :meth:`~exoframe.slave_control.ImpedanceDrive.compute`) and ``"impedance_law"`` (the law's
        compiled call alone, :meth:`~exoframe.slave_control.ImpedanceDrive.solve`), n calls each. Stats are
        :func:`timing_stats`.
    """
    dt = slave.context.dt_s if dt_s is None else float(dt_s)
    st = SlaveState(slave.n_dof)
    slave.read(st)
    q0 = st.q_rad.copy()
    q, dq = q0.copy(), np.zeros(slave.n_dof)
    ns = time.perf_counter_ns
    ticks = [0] * n
    w = 2.0 * math.pi * frequency_hz
    for i in range(n):
        q[:] = q0
        q += amplitude_rad * math.sin(w * i * dt)
        dq.fill(amplitude_rad * w * math.cos(w * i * dt))
        t0 = ns()
        slave.command(q, dq)
        slave.step()
        slave.read(st)
        ticks[i] = ns() - t0
    out = {"tick": timing_stats(ticks)}
    drive = getattr(slave, "impedance_drive", None)
    if drive is not None:
        out["torque_compute"] = time_calls(drive.compute, n)
        out["impedance_law"] = time_calls(drive.solve, n)
    return out
