"""The MuJoCo slave's impedance mode (the shared drive of exoframe.slave_control on MuJoCo's Jacobian and
bias): the slave kit and the impedance kit (closed-form statics against a known push and a rigid wall, the
torque limits) on every arm, and the limits at MuJoCo's physics step (the law runs every substep)."""

from __future__ import annotations

import numpy as np
import pytest
from exoframe_mujoco.slave import MujocoSlave

from exoframe.kinds.slave import SlaveContext, SlaveState
from exoframe.testing import check_impedance_slave, check_slave

DT = 0.002
ROBOTS = ["panda", "kuka_iiwa", "xarm"]


def _factory(robot, **impedance):
    cfg = {"robot": robot, "control_mode": "impedance", **({"impedance": impedance} if impedance else {})}
    return lambda ctx: MujocoSlave(MujocoSlave.Config(**cfg), ctx)


def push_at_hand(slave: MujocoSlave, force_n: np.ndarray) -> None:
    """``force_n`` (base frame = world: the arms stand at the origin) at the end-effector body's origin:
    ``xfrc_applied`` acts at the body's centre of mass, so with the moment ``(p_ee - p_com) x F`` there."""
    d, ee = slave.data, slave.impedance_drive.ee_body
    d.xfrc_applied[ee, :3] = force_n
    d.xfrc_applied[ee, 3:] = np.cross(d.xpos[ee] - d.xipos[ee], force_n)


@pytest.mark.parametrize("robot", ROBOTS)
def test_conformance_impedance_mode(robot):
    """The kit's joint-space move through the task and a null-space posture: a stiffer posture (20 N m/rad,
    inside Franka's example range 0-100) and 2 s to settle, as for the pybullet slave."""
    out = check_slave(_factory(robot, nullspace_stiffness_nm_rad=20.0), settle_steps=1000)
    assert out["model_error_m"] < 1e-9


@pytest.mark.parametrize("robot", ROBOTS)
def test_impedance_kit(robot):
    """A 10 N push settles at F / K, the torque limits hold on a joint step, a wall balances K x penetration."""
    out = check_impedance_slave(_factory(robot), push_at_hand)
    assert out["push_displacement_m"][0] == pytest.approx(out["push_expected_m"], rel=0.05)
    assert out["wall_force_n"] == pytest.approx(-out["wall_spring_n"], rel=0.05)


def test_torque_rate_and_torque_limits_hold_at_every_physics_step():
    """A 0.3 rad step on every joint: every torque stays inside the URDF effort limits and changes by at most
    the Panda's 1000 N m/s x the physics step per step (the law runs every MuJoCo step; the kit sees ticks)."""
    s = MujocoSlave(MujocoSlave.Config(control_mode="impedance"), SlaveContext(dt_s=DT))
    s.start()
    h = s.timestep_s
    drive = s.impedance_drive
    prev = drive.law.tau_prev_nm.copy()
    lim = s.effort_max_nm
    st = SlaveState(7)
    s.read(st)
    q_t = st.q_rad + 0.3
    worst_rate = worst_tau = 0.0
    applied = s.data.qfrc_applied
    for _ in range(150):
        s.command(q_t, np.zeros(7))
        for _ in range(s.substeps):  # one physics step at a time, to see every torque
            s._mj.mj_step1(s.model, s.data)
            applied[:] = drive.compute()
            tau = applied.copy()
            s._mj.mj_step2(s.model, s.data)
            worst_rate = max(worst_rate, float(np.max(np.abs(tau - prev))))
            worst_tau = max(worst_tau, float(np.max(np.abs(tau) / lim)))
            prev = tau
    assert worst_rate <= 1000.0 * h + 1e-9
    assert worst_tau <= 1.0 + 1e-12
    assert worst_rate > 0.5 * 1000.0 * h  # the step did drive the rate limit
