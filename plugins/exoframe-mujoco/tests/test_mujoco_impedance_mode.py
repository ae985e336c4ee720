"""The MuJoCo slave's impedance mode (the shared law of exoframe.slave_control on MuJoCo's Jacobian and bias):
the conformance kit, closed-form statics against a known push and a rigid wall, the torque limits."""

from __future__ import annotations

import numpy as np
import pytest
from exoframe_mujoco.slave import MujocoSlave

from exoframe.kinds.slave import SlaveContext, SlaveState
from exoframe.kinematics import ArmModel, DampedNewtonIK, quat_xyzw_to_matrix
from exoframe.testing import check_slave

DT = 0.002
K_DEFAULT_N_M = 200.0  # ImpedanceConfig's translational stiffness (Franka example controller)


def _slave(scene=None, **kw):
    s = MujocoSlave(MujocoSlave.Config(control_mode="impedance", **kw), SlaveContext(dt_s=DT, scene=scene))
    s.start()
    return s


@pytest.mark.parametrize("robot", ["panda", "kuka_iiwa", "xarm"])
def test_conformance_impedance_mode(robot):
    """The kit's joint-space move through the task and a null-space posture: a stiffer posture (20 N m/rad,
    inside Franka's example range 0-100) and 2 s to settle, as for the pybullet slave."""
    cfg = {"robot": robot, "control_mode": "impedance", "impedance": {"nullspace_stiffness_nm_rad": 20.0}}
    out = check_slave(lambda ctx: MujocoSlave(MujocoSlave.Config(**cfg), ctx), settle_steps=1000)
    assert out["model_error_m"] < 1e-9


def test_a_static_10_n_push_displaces_the_hand_by_force_over_stiffness():
    """10 N along base x on the end-effector body (MuJoCo's xfrc_applied): with gravity and Coriolis from the
    same model, the hand settles at F / K = 50 mm from its target (closed form), within 5 %, not sideways."""
    s = _slave()
    st = SlaveState(7)
    s.read(st)
    q0, p0 = st.q_rad.copy(), st.ee_pos_m.copy()
    disp = []
    for k in range(1750):
        s.command(q0, np.zeros(7))
        s.data.xfrc_applied[s._ee, :3] = (10.0, 0.0, 0.0)
        s.step()
        s.read(st)
        if k >= 1500:
            disp.append(st.ee_pos_m - p0)
    d = np.mean(disp, axis=0)
    assert d[0] == pytest.approx(10.0 / K_DEFAULT_N_M, rel=0.05)
    assert abs(d[1]) < 0.05 * d[0] and abs(d[2]) < 0.05 * d[0]


def test_pushing_into_a_rigid_wall_the_contact_force_is_stiffness_times_penetration_of_the_target():
    """A target 20 mm behind a rigid wall: the contact force on the robot (its reported wrench) balances the
    impedance spring, -K (x_target - x_hand) along x, within 5 %: newtons, not a position servo's push."""
    s0 = _slave()
    st = SlaveState(7)
    s0.read(st)
    q0, p0, quat0 = st.q_rad.copy(), st.ee_pos_m.copy(), st.ee_quat_xyzw.copy()
    arm = ArmModel.from_slave(s0)
    ik = DampedNewtonIK(arm)
    q_t = np.zeros(7)
    target = p0 + np.array([0.12, 0.0, 0.0])
    rot = np.zeros((3, 3))
    quat_xyzw_to_matrix(quat0, rot)
    assert ik.solve(target, rot, q0, q_t)
    s = _slave(scene={"obstacles": [{"kind": "wall", "axis": "x", "surface_m": float(p0[0] + 0.1)}]})
    fx, gap = [], []
    for k in range(1500):
        a = min(1.0, k / 250)  # the target ramps in over 0.5 s, as the motion filter would
        s.command(q0 + a * (q_t - q0), np.zeros(7))
        s.step()
        s.read(st)
        if k >= 1250:
            fx.append(st.wrench_n[0])
            gap.append(target[0] - st.ee_pos_m[0])
    spring = K_DEFAULT_N_M * np.mean(gap)
    assert spring > 2.0  # in contact, pushing
    assert np.mean(fx) == pytest.approx(-spring, rel=0.05)
    assert np.max(np.abs(fx)) < 20.0


def test_torque_rate_and_torque_limits_hold_on_a_target_step():
    """A 0.3 rad step on every joint: every torque stays inside the URDF effort limits and changes by at most
    the Panda's 1000 N m/s x the physics step per step (the law runs every MuJoCo step)."""
    s = _slave()
    h = s.timestep_s
    prev = s._drive.law.tau_prev_nm.copy()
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
            s._drive.compute(applied)
            tau = applied.copy()
            s._mj.mj_step2(s.model, s.data)
            worst_rate = max(worst_rate, float(np.max(np.abs(tau - prev))))
            worst_tau = max(worst_tau, float(np.max(np.abs(tau) / lim)))
            prev = tau
    assert worst_rate <= 1000.0 * h + 1e-9
    assert worst_tau <= 1.0 + 1e-12
    assert worst_rate > 0.5 * 1000.0 * h  # the step did drive the rate limit
