"""The friction feed-forward: zero in its deadband, bounded, along the motion; on the simulated device it
makes a pushed joint coast further but never starts or speeds up one."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from exoframe.control.friction_ff import FrictionFeedForward
from exoframe.exo.as_built import AsBuiltDevice
from exoframe.exo.model import ExoModel

DEV = AsBuiltDevice.from_seed(3)


def _ff(fraction=0.8, max_nm=1.0):
    return FrictionFeedForward(DEV.coulomb_nm, DEV.viscous_nm_s, 0.05, fraction, max_nm)


def test_zero_in_the_deadband_along_the_motion_and_bounded():
    ff = _ff(max_nm=0.2)
    assert np.all(ff(np.full(7, 0.049)) == 0.0) and np.all(ff(np.full(7, -0.05)) == 0.0)
    full = ff(np.full(7, 0.5))
    np.testing.assert_allclose(full, np.minimum(0.2, 0.8 * (DEV.coulomb_nm + DEV.viscous_nm_s * 0.5)))
    np.testing.assert_allclose(ff(np.full(7, -0.5)), -full)
    half = ff(np.full(7, 0.075))  # half-way up the ramp
    np.testing.assert_allclose(half, np.minimum(0.2, 0.5 * 0.8 * (DEV.coulomb_nm + DEV.viscous_nm_s * 0.075)))
    with pytest.raises(ValueError, match="non-negative"):
        FrictionFeedForward(-DEV.coulomb_nm, DEV.viscous_nm_s, 0.05, 0.8, 1.0)


def _coast(ff, v0: float, joint: int = 3, steps: int = 1000):
    sys.path.insert(0, str(Path(__file__).parents[2] / "plugins" / "exoframe-aimech" / "tests"))
    from aimech_helpers import sim_config

    from exoframe_aimech.motor_sim import MotorSimulator

    true = ExoModel(339.0, 256.0, inertias=DEV.inertias())
    sim = MotorSimulator(sim_config(), 0.002, device=DEV)
    for m in sim.motors:
        m.enabled, m.rs_mode = True, 2
    sim.motor(joint).dq = v0
    q0 = sim.motor(joint).q
    speeds = []
    for _ in range(steps):
        q = np.array([m.q for m in sim.motors])
        dq = np.array([m.dq for m in sim.motors])
        tau = true.gravity(q)
        if ff is not None:
            ff.add(dq, tau)
        for m in sim.motors:
            m.cmd = (0.0, 0.0, 0.0, 0.0, tau[m.index] * m.joint.direction / m.joint.gear)
        sim._step_all()
        speeds.append(abs(sim.motor(joint).dq))
    return abs(sim.motor(joint).q - q0), np.array(speeds)


def test_on_the_device_it_lightens_a_moving_joint_and_never_drives_one():
    at_rest, _ = _coast(_ff(), 0.0, steps=300)
    assert at_rest == 0.0  # a joint at rest stays at rest: the deadband
    without, _ = _coast(None, 0.6)
    with_ff, speeds = _coast(_ff(), 0.6)
    assert with_ff > 1.5 * without  # the elbow pushed at 0.6 rad/s coasts further with the term
    assert speeds.max() <= 0.6 + 1e-9 and speeds[-1] == 0.0  # never faster than the push, and it stops
