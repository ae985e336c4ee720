"""The pybullet slave's impedance mode (the shared law of exoframe.slave_control on pybullet's own Jacobian
and inverse dynamics): closed-form statics against a known push and a rigid wall, and the conformance kit."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from exoframe.kinds.slave import SlaveContext, SlaveState
from exoframe.kinematics import ArmModel, DampedNewtonIK, quat_xyzw_to_matrix
from exoframe.testing import check_slave
from exoframe_pybullet.slave import PybulletSlave

DT = 0.002
K_DEFAULT_N_M = 200.0  # ImpedanceConfig's translational stiffness (Franka example controller)


def _slave(scene=None, **kw):
    s = PybulletSlave(PybulletSlave.Config(control_mode="impedance", **kw), SlaveContext(dt_s=DT, scene=scene))
    s.start()
    return s


def _ee_link(s):
    return next(j for j in range(p.getNumJoints(s.body_id, physicsClientId=s.client_id))
                if p.getJointInfo(s.body_id, j, physicsClientId=s.client_id)[12].decode() == s.ee_frame)


@pytest.mark.parametrize("robot", ["panda"])
def test_conformance_impedance_mode(robot):
    """The kit's joint-space move: a compliant Cartesian impedance (Franka's example gains: the wrist's
    rotation is overdamped, D/K = 0.6 s) reaches joint targets only through the task and a null-space
    posture, so a stiffer posture (20 N m/rad, inside Franka's example range 0-100) and 2 s to settle."""
    cfg = {"robot": robot, "control_mode": "impedance", "impedance": {"nullspace_stiffness_nm_rad": 20.0}}
    out = check_slave(lambda ctx: PybulletSlave(PybulletSlave.Config(**cfg), ctx), settle_steps=1000)
    assert out["model_error_m"] < 1e-6


def test_a_static_10_n_push_displaces_the_hand_by_force_over_stiffness():
    """10 N along base x at the end-effector: with gravity compensated by the same model, the hand settles at
    F / K = 50 mm from its target (closed form), within 5 %, and not sideways."""
    s = _slave()
    try:
        st = SlaveState(7)
        s.read(st)
        q0, p0 = st.q_rad.copy(), st.ee_pos_m.copy()
        link, force = _ee_link(s), np.array([10.0, 0.0, 0.0])
        disp = []
        for k in range(1750):
            s.command(q0, np.zeros(7))
            p.applyExternalForce(s.body_id, link, force.tolist(), st.ee_pos_m.tolist(), p.WORLD_FRAME,
                                 physicsClientId=s.client_id)
            s.step()
            s.read(st)
            if k >= 1500:
                disp.append(st.ee_pos_m - p0)
        d = np.mean(disp, axis=0)
        assert d[0] == pytest.approx(force[0] / K_DEFAULT_N_M, rel=0.05)
        assert abs(d[1]) < 0.05 * d[0] and abs(d[2]) < 0.05 * d[0]
    finally:
        s.close()


def test_pushing_into_a_rigid_wall_the_contact_force_is_stiffness_times_penetration_of_the_target():
    """A target behind a rigid wall: the wall stops the hand (its first contact is the hand's edge, turned 45
    degrees in the ready pose) and the contact force on the robot (its reported wrench) balances the
    impedance spring, -K (x_target - x_hand) along x, within 5 %: newtons, not a position servo's impulses."""
    s0 = _slave()
    st = SlaveState(7)
    s0.read(st)
    q0, p0, quat0 = st.q_rad.copy(), st.ee_pos_m.copy(), st.ee_quat_xyzw.copy()
    arm = ArmModel.from_slave(s0)
    s0.close()
    ik = DampedNewtonIK(arm)
    q_t = np.zeros(7)
    target = p0 + np.array([0.12, 0.0, 0.0])
    rot = np.zeros((3, 3))
    quat_xyzw_to_matrix(quat0, rot)
    assert ik.solve(target, rot, q0, q_t)
    s = _slave(scene={"obstacles": [{"kind": "wall", "axis": "x", "surface_m": float(p0[0] + 0.1)}]})
    try:
        fx, gap = [], []
        for k in range(1500):
            # ramp the target in over 0.5 s, as the motion filter would
            a = min(1.0, k / 250)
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
    finally:
        s.close()


def test_torque_rate_and_torque_limits_hold_on_a_target_step():
    """A 0.3 rad step on every joint: every commanded torque stays inside the URDF effort limits and changes by
    at most the Panda's 1000 N m/s x dt per step."""
    s = _slave()
    try:
        st = SlaveState(7)
        s.read(st)
        q_t = st.q_rad + 0.3
        prev = s._drive.law.tau_prev_nm.copy()  # the torque the joints hold now (the bias at start)
        lim = s.effort_max_nm
        worst_rate, worst_tau = 0.0, 0.0
        for _ in range(300):
            s.command(q_t, np.zeros(7))
            s.step()
            tau = s._drive.tau
            worst_rate = max(worst_rate, float(np.max(np.abs(tau - prev))))
            worst_tau = max(worst_tau, float(np.max(np.abs(tau) / lim)))
            prev = tau.copy()
        assert worst_rate <= 1000.0 * DT + 1e-9
        assert worst_tau <= 1.0 + 1e-12
        assert worst_rate > 0.5 * 1000.0 * DT  # the step did drive the rate limit
    finally:
        s.close()


def test_the_bench_entry_reports_each_mode_through_the_hook():
    from exoframe.hooks import plugin_manager

    impls = [i for i in plugin_manager().hook.exoframe_benchmarks.get_hookimpls() if i.plugin_name == "pybullet"]
    assert len(impls) == 1
    run = dict(impls[0].function())["pybullet"]
    out = run(20)
    assert set(out) == {"position", "torque", "impedance"}
    assert out["impedance"]["impedance_law"]["n"] == 20
    assert 0 < out["impedance"]["impedance_law"]["p50_us"] < out["impedance"]["tick"]["p99_us"] * 10
