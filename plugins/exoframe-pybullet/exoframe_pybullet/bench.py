"""``bench_pybullet(n)``: the pybullet slave's per-tick cost in each control mode. A benchmark, not a test.

One tick = ``command`` + ``step`` (the physics step and, in the torque modes, the torque computation) +
``read``, on the Panda following a slow joint sinusoid in free space (the shared loop,
:func:`exoframe.testing.time_slave_ticks`); in impedance mode also the drive's torque computation and the
shared law's compiled call on their own.
"""

from __future__ import annotations

from exoframe.testing import time_slave_ticks


def bench_mode(mode: str, n: int, dt_s: float = 0.002) -> dict:
    """Per-tick cost (us) of the Panda in ``mode`` over ``n`` ticks; with the split of the torque computation."""
    from exoframe.kinds.slave import SlaveContext
    from exoframe_pybullet.slave import PybulletSlave

    s = PybulletSlave(PybulletSlave.Config(control_mode=mode), SlaveContext(dt_s=dt_s))
    s.start()
    try:
        return time_slave_ticks(s, n)
    finally:
        s.close()


def bench_pybullet(n: int) -> dict:
    """Per-tick cost of the position, computed-torque and impedance modes (n ticks each), us."""
    return {mode: bench_mode(mode, n) for mode in ("position", "torque", "impedance")}
