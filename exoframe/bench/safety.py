"""Benchmarks of the per-tick safety code: ``bench_safety(n)`` (exposed through ``exoframe bench``).

Targets: master envelope <= 20 us p99 per tick; slave QP filter + Ruckig <= 50 us p99 per tick.
"""

from __future__ import annotations

import math
import time

import numpy as np


def _stats(ns: np.ndarray) -> dict:
    us = ns / 1e3
    return {"p50_us": float(np.percentile(us, 50)), "p99_us": float(np.percentile(us, 99)),
            "max_us": float(us.max()), "n": int(us.size)}


def bench_master_envelope(n: int) -> dict:
    """The envelope on a 1 kHz trajectory that crosses the speed and acceleration limits."""
    from exoframe.profile import new_profile
    from exoframe.safety.master_envelope import MasterEnvelope

    dt = 0.001
    env = MasterEnvelope(new_profile("bench"), dt)
    q, dq, tau, out = np.zeros(7), np.zeros(7), np.zeros(7), np.zeros(7)
    phase = np.linspace(0.0, 1.0, 7)
    ns = np.empty(n, dtype=np.int64)
    clock = time.perf_counter_ns
    for k in range(n):
        s = 2.0 * math.pi * 0.5 * k * dt
        np.multiply(phase, 0.0, out=dq)
        dq += 2.4 * math.sin(s)  # peaks above 120 deg/s
        tau[:] = 30.0 * math.cos(s)  # beyond the wrist bounds
        t0 = clock()
        env.apply(q, dq, tau, out)
        ns[k] = clock() - t0
    return _stats(ns)


def bench_slave_filter(n: int, backend: str = "daqp") -> dict:
    """QP safety filter + Ruckig on the pybullet Panda's pinocchio model, with a workspace box and master jumps."""
    import os

    import pybullet_data

    from exoframe.kinematics.arm_model import ArmModel
    from exoframe.safety.slave_filter import SlaveMotionFilter
    from exoframe.safety.slave_kinematics import EEKinematics

    names = [f"panda_joint{i}" for i in range(1, 8)]
    arm = ArmModel.from_urdf(os.path.join(pybullet_data.getDataPath(), "franka_panda/panda.urdf"), names,
                             "panda_grasptarget", "panda_link0",
                             locked_q={"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02})
    q0 = np.array([0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4])
    f = SlaveMotionFilter(7, arm.q_min_rad + 0.035, arm.q_max_rad - 0.035, 2.0, 3.6, 60.0, 0.001,
                          kinematics=EEKinematics(arm), backend=backend,
                          workspace_min_m=[0.2, -0.4, 0.1], workspace_max_m=[0.7, 0.4, 0.8])
    f.reset(q0)
    qo, dqo, req = np.zeros(7), np.zeros(7), np.zeros(7)
    ns = np.empty(n, dtype=np.int64)
    clock = time.perf_counter_ns
    amp = np.array([0.4, 0.3, 0.3, 0.3, 0.4, 0.3, 0.4])
    for k in range(n):
        s = 2.0 * math.pi * 0.5 * k * 0.001
        np.multiply(amp, math.sin(s), out=req)
        req += q0
        if (k // 1000) % 2:
            req += 0.3  # a master jump every second
        t0 = clock()
        f.apply(req, qo, dqo)
        ns[k] = clock() - t0
    return _stats(ns)


def bench_safety(n: int = 5000) -> dict:
    """``{"master_envelope": {p50_us, p99_us, ...}, "slave_filter": {...}}`` over ``n`` ticks each."""
    return {"master_envelope": bench_master_envelope(n), "slave_filter": bench_slave_filter(n)}


if __name__ == "__main__":  # pragma: no cover
    import json

    print(json.dumps(bench_safety(), indent=2))
