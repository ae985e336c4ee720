"""``bench_mujoco(n)``: MuJoCo's own step and the MuJoCo slave's per-tick cost per control mode. A benchmark,
not a test.

One tick = ``command`` + ``step`` (``substeps`` MuJoCo steps with the control law inside each) + ``read``, on
the Panda following a slow joint sinusoid in free space, at the default 500 Hz tick and 2 substeps. Beside it:
``mj_step`` alone on the same model (MuJoCo's physics without the plugin), and in impedance mode the torque
computation and the shared law's compiled call on their own. ``exoframe bench`` runs the pybullet entry in the
same run, for the comparison.
"""

from __future__ import annotations

import time

import numpy as np


def _stats(samples_ns) -> dict:
    a = np.asarray(samples_ns, dtype=float) / 1e3
    return {"p50_us": float(np.percentile(a, 50)), "p99_us": float(np.percentile(a, 99)), "n": int(a.size)}


def bench_mode(mode: str, n: int, dt_s: float = 0.002) -> dict:
    """Per-tick cost (us) of the MuJoCo Panda in ``mode`` over ``n`` ticks, with MuJoCo's bare step."""
    import mujoco

    from exoframe.kinds.slave import SlaveContext, SlaveState
    from exoframe_mujoco.slave import MujocoSlave

    s = MujocoSlave(MujocoSlave.Config(control_mode=mode), SlaveContext(dt_s=dt_s))
    s.start()
    try:
        st = SlaveState(s.n_dof)
        s.read(st)
        q0 = st.q_rad.copy()
        q, dq = q0.copy(), np.zeros(s.n_dof)
        ns = time.perf_counter_ns
        ticks = [0] * n
        for i in range(n):
            q[:] = q0
            q += 0.1 * np.sin(2 * np.pi * 0.5 * i * dt_s)
            t0 = ns()
            s.command(q, dq)
            s.step()
            s.read(st)
            ticks[i] = ns() - t0
        out = {"substeps": s.substeps, "tick": _stats(ticks)}
        m, d = s.model, s.data
        steps = [0] * n
        for i in range(n):
            t0 = ns()
            mujoco.mj_step(m, d)
            steps[i] = ns() - t0
        out["mj_step"] = _stats(steps)
        drive = s._drive
        if drive is not None:
            comp, lawt = [0] * n, [0] * n
            tau = np.zeros(s.n_dof)
            for i in range(n):
                t0 = ns()
                drive.compute(tau)
                comp[i] = ns() - t0
            args = (drive._qpos, drive._qvel, drive.ee_pos, drive.ee_quat, drive.target_pos, drive.target_quat,
                    drive.q_target, drive.jac, drive.bias, drive.tau, drive.dq_target)
            for i in range(n):
                t0 = ns()
                drive.law.compute(*args)
                lawt[i] = ns() - t0
            out["torque_compute"] = _stats(comp)
            out["impedance_law"] = _stats(lawt)
        return out
    finally:
        s.close()


def bench_mujoco(n: int) -> dict:
    """Per-tick cost of the position and impedance modes and MuJoCo's bare step (n each), us."""
    return {mode: bench_mode(mode, n) for mode in ("position", "impedance")}
