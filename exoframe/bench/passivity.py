"""``bench_passivity(n)``: the passivity layer's per-tick cost (each port's ``apply``), in microseconds.

The master port runs on a station-like torque, gravity and joint-speed set; the slave port on a reference
pressing into a force, with a budget that runs out half-way so the controller's branch is timed too. The
ports are timed in alternating blocks with an empty call of the same shape (``baseline``), so the figure
beside the stages is the layer's own cost on the same host, at the same moment."""

from __future__ import annotations

import time

import numpy as np

from exoframe.bench.feedback import _percentiles
from exoframe.control.passivity import MasterPassivity, SlavePassivity
from exoframe.messages import MasterSample, SlaveReport

DT = 0.002


def bench_passivity(n: int = 20000) -> dict:
    """{"master_port", "slave_port", "both", "baseline"}: {p50_us, p99_us, max_us, n} over ``n`` ticks each."""
    rng = np.random.default_rng(0)
    mp, sp = MasterPassivity(DT), SlavePassivity(DT)
    smp, rep = MasterSample(), SlaveReport()  # the records' own (unaligned) arrays, as the stations pass them
    tau, g = np.zeros(7), rng.normal(size=7)
    dq = smp.dq_rad_s
    rep.wrench_n[:3] = (0.0, 0.0, 20.0)
    clock = time.perf_counter_ns
    t_m = np.empty(n, dtype=np.int64)
    t_s = np.empty(n, dtype=np.int64)
    t_b = np.empty(n, dtype=np.int64)

    def empty(*_a) -> None:
        return None

    for k in range(n):
        ph = k * 1e-3
        dq[:] = 0.3 * np.sin(ph + np.arange(7))
        tau[:] = g + 2.0 * np.cos(ph + np.arange(7))
        smp.ee_pos_m[2] = -1e-5 * k
        budget = 0.5 * 1e-3 if k < n // 2 else 0.0
        a = clock()
        mp.apply(tau, g, dq, budget)
        b = clock()
        sp.apply(smp.ee_pos_m, True, rep.wrench_n, 0.5, budget)
        c = clock()
        empty(tau, g, dq, budget)
        d = clock()
        t_m[k], t_s[k], t_b[k] = b - a, c - b, d - c
    return {"master_port": _percentiles(t_m), "slave_port": _percentiles(t_s), "both": _percentiles(t_m + t_s),
            "baseline": _percentiles(t_b)}
