"""``bench_feedback(n)``: per-tick cost of each built-in feedback strategy (C0-C3), in microseconds."""

from __future__ import annotations

import time

import numpy as np

from exoframe.builtin.strategies import STRATEGIES, make_strategy
from exoframe.kinds.feedback import FeedbackInput, FeedbackOutput


def _percentiles(samples_ns: np.ndarray) -> dict:
    us = samples_ns / 1e3
    return {"p50_us": float(np.percentile(us, 50)), "p99_us": float(np.percentile(us, 99)),
            "max_us": float(us.max()), "n": int(us.size)}


def bench_feedback(n: int = 20000) -> dict:
    """Time ``compute`` of each strategy over ``n`` ticks of a changing contact; {name: {p50_us, p99_us, ...}}."""
    rng = np.random.default_rng(0)
    inp, out = FeedbackInput(), FeedbackOutput()
    jac = rng.normal(size=(3, 7)) * 0.3
    result = {}
    for name in STRATEGIES:
        strat = make_strategy(name)
        strat.reset()
        times = np.empty(n, dtype=np.int64)
        clock = time.perf_counter_ns
        for k in range(n):
            # a contact force ramping through F_safe and back, so every branch is exercised
            inp.f_ref_n[2] = 4.0 * np.sin(k * 1e-3)
            inp.p_act_m[2] = 1e-3 * np.sin(k * 2e-3)
            inp.jac_p[:, :] = jac
            t0 = clock()
            strat.compute(inp, out)
            times[k] = clock() - t0
        result[name] = _percentiles(times)
    return result
