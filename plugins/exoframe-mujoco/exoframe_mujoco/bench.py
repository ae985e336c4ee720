"""``bench_mujoco(n)``: MuJoCo's own step and the MuJoCo slave's per-tick cost per control mode. A benchmark,
not a test.

One tick = ``command`` + ``step`` (``substeps`` MuJoCo steps with the control law inside each) + ``read``, on
the Panda following a slow joint sinusoid in free space, at the default 500 Hz tick and 2 substeps (the shared
loop, :func:`exoframe.testing.time_slave_ticks`, as the pybullet entry). Beside it: ``mj_step`` alone on the
same model (MuJoCo's physics without the plugin), and in impedance mode the drive's torque computation and the
shared law's compiled call on their own. ``exoframe bench`` runs the pybullet entry in the same run, for the
comparison.
"""

from __future__ import annotations

from exoframe.testing import time_calls, time_slave_ticks


def bench_mode(mode: str, n: int, dt_s: float = 0.002) -> dict:
    """Per-tick cost (us) of the MuJoCo Panda in ``mode`` over ``n`` ticks, with MuJoCo's bare step."""
    import mujoco

    from exoframe.kinds.slave import SlaveContext
    from exoframe_mujoco.slave import MujocoSlave

    s = MujocoSlave(MujocoSlave.Config(control_mode=mode), SlaveContext(dt_s=dt_s))
    s.start()
    try:
        out = {"substeps": s.substeps, **time_slave_ticks(s, n)}
        m, d, step = s.model, s.data, mujoco.mj_step
        out["mj_step"] = time_calls(lambda: step(m, d), n)
        return out
    finally:
        s.close()


def bench_mujoco(n: int) -> dict:
    """Per-tick cost of the position and impedance modes and MuJoCo's bare step (n each), us."""
    return {mode: bench_mode(mode, n) for mode in ("position", "impedance")}
