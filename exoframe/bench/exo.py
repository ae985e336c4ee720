"""``bench_exo``: per-tick cost of the exo model (targets: update <= 15 us p99, arm-length update <= 5 us)."""

from __future__ import annotations

import time

import numpy as np


def _stats(ns: list[int]) -> dict:
    a = np.asarray(ns[len(ns) // 10:], dtype=float) / 1000.0  # first 10 % = warm-up
    return {"p50_us": float(np.percentile(a, 50)), "p99_us": float(np.percentile(a, 99)),
            "max_us": float(a.max()), "n": int(a.size)}


def bench_exo(n: int = 5000) -> dict:
    """Time ExoModel.update (FK + Jacobian + G) and a live arm-length update that changes the model every call.

    Returns {"update": {...}, "update_with_passive": {...}, "arm_length_update": {...},
    "arm_length_no_change": {...}}, each with p50_us / p99_us / max_us / n.
    """
    from exoframe.exo.arm_length import LiveArmLength
    from exoframe.exo.model import ExoModel

    n = max(int(n), 100)
    exo = ExoModel(339.0, 256.0)
    rng = np.random.default_rng(0)
    qs = exo.home_q_rad + rng.uniform(-0.3, 0.3, (n, 7))
    passive = np.zeros(6)
    clock = time.perf_counter_ns
    upd, upd_p, arm, arm_same = [], [], [], []
    for i in range(n):
        q = qs[i]
        t0 = clock()
        exo.update(q)
        upd.append(clock() - t0)
    for i in range(n):
        q = qs[i]
        t0 = clock()
        exo.update(q, passive)
        upd_p.append(clock() - t0)
    live = LiveArmLength(exo, (25.0, 267.5), (20.0, 210.0), tolerance_mm=0.5)
    volts = [(2.5 + 0.1 * (i % 2), 2.0 + 0.1 * (i % 2)) for i in range(n)]  # 2.5 mm / 2 mm steps: always applied
    for vu, vf in volts:
        t0 = clock()
        live.update_from_voltages(vu, vf)
        arm.append(clock() - t0)
    for _ in range(n):
        t0 = clock()
        live.update_from_voltages(2.5, 2.0)
        arm_same.append(clock() - t0)
    return {"update": _stats(upd), "update_with_passive": _stats(upd_p), "arm_length_update": _stats(arm),
            "arm_length_no_change": _stats(arm_same)}
