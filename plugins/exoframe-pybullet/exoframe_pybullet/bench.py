"""``bench_pybullet(n)``: the pybullet slave's per-tick cost in each control mode. A benchmark, not a test.

One tick = ``command`` + ``step`` (the physics step and, in the torque modes, the torque computation) +
``read``, on the Panda following a slow joint sinusoid in free space; reported per mode, and the impedance
law's own compiled call (``CartesianImpedance.compute``) on its own.
"""

from __future__ import annotations

import time

import numpy as np


def _stats(samples_ns) -> dict:
    a = np.asarray(samples_ns, dtype=float) / 1e3
    return {"p50_us": float(np.percentile(a, 50)), "p99_us": float(np.percentile(a, 99)), "n": int(a.size)}


def bench_mode(mode: str, n: int, dt_s: float = 0.002) -> dict:
    """Per-tick cost (us) of the Panda in ``mode`` over ``n`` ticks; with the split of the torque computation."""
    from exoframe.kinds.slave import SlaveContext, SlaveState
    from exoframe_pybullet.slave import PybulletSlave

    s = PybulletSlave(PybulletSlave.Config(control_mode=mode), SlaveContext(dt_s=dt_s))
    s.start()
    try:
        st = SlaveState(s.n_dof)
        s.read(st)
        q0 = st.q_rad.copy()
        q, dq = q0.copy(), np.zeros(s.n_dof)
        ticks = [0] * n
        ns = time.perf_counter_ns
        for i in range(n):
            q[:] = q0
            q += 0.1 * np.sin(2 * np.pi * 0.5 * i * dt_s)
            t0 = ns()
            s.command(q, dq)
            s.step()
            s.read(st)
            ticks[i] = ns() - t0
        out = {"tick": _stats(ticks)}
        drive = getattr(s, "_drive", None)
        if drive is not None:  # the torque computation alone (pybullet queries + the compiled law)
            comp = [0] * n
            for i in range(n):
                t0 = ns()
                drive.compute(q)
                comp[i] = ns() - t0
            law = drive.law
            args = (drive.q, drive.dq, drive.ee_pos, drive.ee_quat, drive.target_pos, drive.target_quat,
                    drive.q_target, drive.jac, drive.bias, drive.tau)
            lawt = [0] * n
            for i in range(n):
                t0 = ns()
                law.compute(*args)
                lawt[i] = ns() - t0
            out["torque_compute"] = _stats(comp)
            out["impedance_law"] = _stats(lawt)
        return out
    finally:
        s.close()


def bench_pybullet(n: int) -> dict:
    """Per-tick cost of the position, computed-torque and impedance modes (n ticks each), us."""
    return {mode: bench_mode(mode, n) for mode in ("position", "torque", "impedance")}
