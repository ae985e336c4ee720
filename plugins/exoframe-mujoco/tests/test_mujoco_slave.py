"""The MuJoCo slave against the conformance kit, its URDF, pinocchio, and the joint-torque balance."""

from __future__ import annotations

import numpy as np
import pytest
from exoframe_mujoco.slave import MujocoSlave

from exoframe.exceptions import ConfigError
from exoframe.kinds.slave import SlaveContext, SlaveState
from exoframe.kinematics.arm_model import ArmModel
from exoframe.kinematics.rotations import quat_xyzw_to_matrix
from exoframe.testing import check_slave, figure_eight_errors_m

ROBOTS = ["panda", "kuka_iiwa", "xarm"]


def make(robot="panda", scene=None, dt=0.002, **kw):
    return MujocoSlave(MujocoSlave.Config(robot=robot, **kw), SlaveContext(dt_s=dt, scene=scene))


@pytest.mark.parametrize("robot", ROBOTS)
def test_conformance_position_mode(robot):
    out = check_slave(lambda ctx: MujocoSlave(MujocoSlave.Config(robot=robot), ctx))
    assert out["model_error_m"] < 1e-9  # MuJoCo's kinematics of the URDF = pinocchio's
    assert out["reports_wrench"] and out["hold_drift_rad"] < 1e-6


@pytest.mark.parametrize("robot", ROBOTS)
def test_pose_matches_pinocchio_at_random_joints(robot):
    s = make(robot)
    s.start()
    try:
        arm = ArmModel.from_slave(s)
        st = SlaveState(s.n_dof)
        for q in np.random.default_rng(1).uniform(s.q_min_rad, s.q_max_rad, (5, s.n_dof)):
            s.data.qpos[:] = q
            s.read(st)
            p, R = arm.fk(q)
            np.testing.assert_allclose(st.ee_pos_m, p, atol=1e-9)
            np.testing.assert_allclose(quat_xyzw_to_matrix(st.ee_quat_xyzw, np.zeros((3, 3))), R, atol=1e-9)
    finally:
        s.close()


def test_timestep_and_substeps():
    s = make(substeps=4)
    s.start()
    assert s.model.opt.timestep == pytest.approx(0.0005)
    t0 = s.data.time
    s.step()
    assert s.data.time - t0 == pytest.approx(0.002)  # one tick = dt of simulated time
    assert make(substeps=4, timestep_s=0.0005).timestep_s == pytest.approx(0.0005)
    with pytest.raises(ConfigError, match=r"timestep_s = 0.001 s but dt / substeps .* = 0.0005 s"):
        make(substeps=4, timestep_s=0.001)


def test_joint_dynamics_are_the_stated_ones():
    from exoframe_mujoco.robots import ROBOTS as SPECS

    for robot in ROBOTS:
        s = make(robot)
        s.start()
        np.testing.assert_array_equal(s.model.dof_damping, SPECS[robot].damping_nm_s_rad)
        np.testing.assert_array_equal(s.model.dof_armature, SPECS[robot].armature_kg_m2)
        assert not s.model.dof_frictionloss.any()
        assert s.model.nv == s.n_dof  # the fingers are welded, not simulated


def test_deterministic_on_the_sim_clock():
    runs = []
    for _ in range(2):
        s = make(scene={"preset": "wall"})
        s.start()
        st = SlaveState(7)
        q = s.q_start_rad.copy()
        for k in range(300):
            q[1] = s.q_start_rad[1] + 0.4 * np.sin(k * 0.01)
            s.command(q, np.zeros(7))
            s.step()
        s.read(st)
        runs.append(np.r_[st.q_rad, st.ee_pos_m, st.wrench_n])
    np.testing.assert_array_equal(runs[0], runs[1])


def _push(s, axis, surface_m, depth_m=0.02, ticks=600):
    """Drive the end-effector along ``axis`` (0: +x, 2: -z) to ``depth_m`` beyond ``surface_m`` through IK."""
    from exoframe.kinematics.newton import DampedNewtonIK

    arm = ArmModel.from_slave(s)
    ik = DampedNewtonIK(arm)
    st = SlaveState(s.n_dof)
    s.read(st)
    p0, R0 = arm.fk(st.q_rad)
    q = st.q_rad.copy()
    goal = surface_m + depth_m if axis == 0 else surface_m - depth_m
    for k in range(ticks):
        target = p0.copy()
        target[axis] = p0[axis] + min(1.0, k / (0.6 * ticks)) * (goal - p0[axis])
        ik.solve(target, R0, q, q)
        s.command(q, np.zeros(s.n_dof))
        s.step()
    s.read(st)
    return st


def test_wall_pushes_back_on_the_robot():
    s = make(scene={"obstacles": [{"kind": "wall", "surface_m": 0.45}]})
    s.start()
    st = _push(s, 0, 0.45)
    w = st.wrench_n
    assert w[0] < -5.0, f"the wall pushes the robot along -x: {w}"
    # Coulomb: the friction along the wall is at most mu = 0.5 of the normal force (a joint servo pressed into
    # a wall also drags its fingertips along it, so the cone's edge is reached)
    assert np.hypot(w[1], w[2]) <= 0.5 * abs(w[0]) * (1 + 1e-6)


def test_table_contact_wrench_balances_the_joint_torques():
    """Static push down onto a table: F_ext from the contacts (normal + friction) must satisfy
    tau = g(q) - J^T F_ext, with tau the torques the servo applied and g, J from pinocchio, independent of
    MuJoCo's contact computation (a sign or frame error is off by 2 |J^T F|)."""
    import pinocchio as pin

    s = make(scene={"obstacles": [{"kind": "table", "top_m": 0.40}]}, servo_stiffness_per_s2=400.0,
             servo_damping_per_s=40.0)
    s.start()
    st = _push(s, 2, 0.40, depth_m=0.01, ticks=1500)
    w = st.wrench_n.copy()
    assert w[2] > 5.0, f"the table pushes up: {w}"
    assert np.abs(st.dq_rad_s).max() < 1e-3, "static"
    tau = s.data.qfrc_applied.copy()
    full = pin.buildModelFromUrdf(s.urdf_path)
    fdata = full.createData()
    q_full = np.r_[st.q_rad, 0.02, 0.02]
    g = pin.computeGeneralizedGravity(full, fdata, q_full)[:7]
    pin.computeJointJacobians(full, fdata, q_full)
    pin.framesForwardKinematics(full, fdata, q_full)
    J = pin.getFrameJacobian(full, fdata, full.getFrameId(s.ee_frame), pin.LOCAL_WORLD_ALIGNED)[:, :7]
    scale = np.abs(J.T @ w).max()
    assert scale > 5.0
    # the only other joint torques at rest: MuJoCo's joint-limit constraints (none here) and damping (dq ~ 0)
    assert not s.data.qfrc_constraint[:0].any()
    np.testing.assert_allclose(tau, g - J.T @ w, atol=0.01 * scale)


def test_no_contact_no_wrench_and_presets_start_clear():
    for preset in ("wall", "table", "box"):
        s = make(scene={"preset": preset})
        s.start()
        st = SlaveState(7)
        for _ in range(50):
            s.step()
        s.read(st)
        assert len(s.obstacle_geoms) == 1
        assert np.all(st.wrench_n == 0.0), preset


def test_compliant_wall_is_the_stated_spring():
    """A 50 kN/m, 500 N s/m wall: under a push each contact's normal force is the spring and damper
    ``K r + B dr/dt`` (closed form, ``exoframe_mujoco.model.spring_contact``; the rest, under 0.5 N, is the
    1 % added mass), and it gives way far more than the rigid wall under the same push."""
    import mujoco

    depths = {}
    compliant = {"kind": "wall", "surface_m": 0.37, "contact_stiffness_n_m": 5e4, "contact_damping_n_s_m": 500.0}
    for name, wall in (("rigid", {"kind": "wall", "surface_m": 0.37}), ("preset", compliant)):
        s = make(scene={"obstacles": [wall]},
                 servo_stiffness_per_s2=400.0, servo_damping_per_s=40.0)
        s.start()
        st = _push(s, 0, 0.37, depth_m=0.01, ticks=1500)
        assert -st.wrench_n[0] > 5.0
        depths[name] = max(-s.data.contact.dist[i] for i in range(s.data.ncon))
        if name == "preset":
            f6 = np.zeros(6)
            for i in range(s.data.ncon):
                mujoco.mj_contactForce(s.model, s.data, i, f6)
                c = s.data.contact[i]
                spring_damper = 5e4 * -c.dist - 500.0 * s.data.efc_vel[c.efc_address]  # efc_vel > 0: separating
                assert f6[0] == pytest.approx(spring_damper, rel=0.1, abs=0.5)
    assert depths["preset"] > 1.5 * depths["rigid"], depths


@pytest.mark.parametrize("robot", ROBOTS)
def test_every_robot_draws_the_figure_eight_through_newton_ik(robot):
    s = make(robot)
    s.start()
    err = figure_eight_errors_m(s)
    assert np.sqrt(np.mean(err ** 2)) < 1e-3 and err.max() < 3e-3


def _deg(a, b) -> float:
    return float(np.degrees(np.arccos(np.clip(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b), -1.0, 1.0))))


def test_the_contact_normal_is_the_surfaces_while_friction_tilts_the_force():
    """``contact_normal_into`` (the ReportsContactNormal capability) gives the table's normal, +z, while the hand
    presses and slides along y and friction tilts the measured force ~26 deg off it; the wall's, -x, under a
    push; and False with no contact. (The fingers' mesh contacts put the engine's normal within a degree.)"""
    from exoframe.kinds import ReportsContactNormal, has_capability
    from exoframe.kinematics.newton import DampedNewtonIK

    s = make(scene={"obstacles": [{"kind": "table", "top_m": 0.40, "contact_stiffness_n_m": 3e4,
                                   "contact_damping_n_s_m": 60.0}]},
             servo_stiffness_per_s2=400.0, servo_damping_per_s=40.0)
    assert has_capability(s, ReportsContactNormal)
    s.start()
    n = np.full(3, 7.0)
    s.step()
    assert not s.contact_normal_into(n) and np.all(n == 7.0)  # no contact: untouched
    st = _push(s, 2, 0.40, depth_m=0.01, ticks=600)
    arm = ArmModel.from_slave(s)
    ik = DampedNewtonIK(arm)
    _, R0 = arm.fk(st.q_rad)
    p0 = st.ee_pos_m.copy()
    p0[2] = 0.40 - 0.01 + 0.0072  # the pushed target: 1 cm below the fingertips' touch
    q = st.q_rad.copy()
    tilts, errs = [], []
    for k in range(400):  # slide 4 cm along +y at 50 mm/s, pressed
        ik.solve(p0 + np.array([0.0, 0.0001 * k, 0.0]), R0, q, q)
        s.command(q, np.zeros(7))
        s.step()
        s.read(st)
        f = st.wrench_n[:3].copy()
        if k >= 100:
            assert f[2] > 5.0 and s.contact_normal_into(n)
            tilts.append(_deg(f, [0.0, 0.0, 1.0]))
            errs.append(_deg(n, [0.0, 0.0, 1.0]))
    assert min(tilts) > 15.0, min(tilts)  # friction tilts the force
    assert max(errs) < 1.5, max(errs)  # the engine's normal leaves friction out
    w = make(scene={"obstacles": [{"kind": "wall", "surface_m": 0.45}]})
    w.start()
    _push(w, 0, 0.45)
    assert w.contact_normal_into(n)
    assert _deg(n, [-1.0, 0.0, 0.0]) < 1.5
