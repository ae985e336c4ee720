"""Damped Newton-Raphson IK and the arm model, checked against pybullet's kinematics and finite differences."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pybullet")
import pybullet as p
import pybullet_data
from scipy.spatial.transform import Rotation

from exoframe.kinematics import ArmModel, DampedNewtonIK, matrix_to_quat_xyzw, quat_xyzw_to_matrix

PANDA = f"{pybullet_data.getDataPath()}/franka_panda/panda.urdf"
JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


@pytest.fixture(scope="module")
def arm():
    return ArmModel.from_urdf(PANDA, JOINTS, "panda_grasptarget", "panda_link0",
                              locked_q={"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02})


@pytest.fixture(scope="module")
def bullet():
    cid = p.connect(p.DIRECT)
    body = p.loadURDF(PANDA, useFixedBase=True, physicsClientId=cid)
    yield cid, body
    p.disconnect(cid)


def bullet_fk(bullet, q):
    cid, body = bullet
    for j, qj in enumerate(q):
        p.resetJointState(body, j, qj, physicsClientId=cid)
    s = p.getLinkState(body, 11, computeForwardKinematics=1, physicsClientId=cid)
    return np.array(s[4]), Rotation.from_quat(s[5]).as_matrix()


def test_model_matches_pybullet_fk(arm, bullet):
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = rng.uniform(arm.q_min_rad, arm.q_max_rad)
        p_pin, R_pin = arm.fk(q)
        p_b, R_b = bullet_fk(bullet, q)
        assert np.allclose(p_pin, p_b, atol=1e-9)
        assert np.allclose(R_pin, R_b, atol=1e-9)


def test_model_rejects_unknown_joint_and_frame():
    with pytest.raises(ValueError, match="panda_joint9.*not found"):
        ArmModel.from_urdf(PANDA, JOINTS[:6] + ["panda_joint9"], "panda_hand")
    with pytest.raises(ValueError, match="frame 'tool0' not found"):
        ArmModel.from_urdf(PANDA, JOINTS, "tool0")


@pytest.mark.parametrize("orientation", [True, False])
def test_solves_reachable_targets_from_nearby_starts(arm, bullet, orientation):
    ik = DampedNewtonIK(arm, orientation=orientation, max_iter=50)
    rng = np.random.default_rng(1)
    out = np.zeros(7)
    for _ in range(20):
        q_goal = np.clip(READY + rng.normal(0, 0.4, 7), arm.q_min_rad + 0.05, arm.q_max_rad - 0.05)
        p_goal, R_goal = bullet_fk(bullet, q_goal)
        q_init = np.clip(q_goal + rng.normal(0, 0.15, 7), arm.q_min_rad, arm.q_max_rad)
        assert ik.solve(p_goal, R_goal, q_init, out), (ik.residual_m, ik.residual_rad)
        p_got, R_got = bullet_fk(bullet, out)
        assert np.linalg.norm(p_got - p_goal) < 1e-5
        assert ik.residual_m == pytest.approx(np.linalg.norm(p_got - p_goal), abs=1e-7)
        if orientation:
            assert Rotation.from_matrix(R_got.T @ R_goal).magnitude() < 1e-4


def test_warm_start_converges_in_one_iteration(arm):
    ik = DampedNewtonIK(arm)
    p0, R0 = arm.fk(READY)
    out = np.zeros(7)
    ik.solve(p0 + np.array([0.0, 0.0006, 0.0003]), R0, READY, out)  # one 500 Hz tick of a 0.3 m/s motion
    assert ik.reached and ik.iterations == 1


def test_joint_limits_are_respected(arm):
    # a target straight up needs joint 4 (upper limit 0 rad) beyond its limit
    ik = DampedNewtonIK(arm, max_iter=40)
    out = np.zeros(7)
    ik.solve(np.array([0.0, 0.0, 1.3]), np.eye(3), READY, out)
    assert (out >= arm.q_min_rad).all() and (out <= arm.q_max_rad).all()


def test_unreachable_returns_best_iterate_never_nan_and_a_nan_target_fails(arm):
    ik = DampedNewtonIK(arm, max_iter=30)
    out = np.zeros(7)
    p0, R0 = arm.fk(READY)
    reached = ik.solve(np.array([3.0, 0.0, 0.5]), R0, READY, out)
    assert not reached and ik.iterations == 30
    assert np.isfinite(out).all()
    p_best, _ = arm.fk(out)
    assert np.linalg.norm(p_best - [3.0, 0.0, 0.5]) == pytest.approx(ik.residual_m, abs=1e-9)
    assert ik.residual_m < np.linalg.norm(p0 - [3.0, 0.0, 0.5])  # it got closer than the start
    # a NaN target is a failed solve with a non-finite result the caller must refuse (issue 16 item 1): never
    # the previous solve's best iterate nor the initial zeros, which the slave would have driven to
    reached = ik.solve(np.array([np.nan, 0.0, 0.5]), R0, READY, out)
    assert not reached and not np.isfinite(out).any() and not np.isfinite(ik.residual_m)
    reached = ik.solve(p0, R0, np.full(7, np.nan), out)
    assert np.isfinite(out).all()


def test_local_jacobian_matches_finite_differences(arm):
    """The IK's step relies on pinocchio's LOCAL frame Jacobian: check it against FD of the FK."""
    import pinocchio as pin

    q = READY + 0.1
    pin.computeJointJacobians(arm.model, arm.data, q)
    pin.framesForwardKinematics(arm.model, arm.data, q)
    J = pin.getFrameJacobian(arm.model, arm.data, arm.ee_frame_id, pin.LOCAL)
    p0, R0 = arm.fk(q)
    h = 1e-6
    for k in range(7):
        dq = np.zeros(7)
        dq[k] = h
        p1, R1 = arm.fk(q + dq)
        v_local = R0.T @ (p1 - p0) / h
        w_local = Rotation.from_matrix(R0.T @ R1).as_rotvec() / h
        assert np.allclose(J[:3, k], v_local, atol=1e-5)
        assert np.allclose(J[3:, k], w_local, atol=1e-5)


def test_quaternion_helpers_match_scipy():
    rng = np.random.default_rng(3)
    R = np.zeros((3, 3))
    qout = np.zeros(4)
    for _ in range(50):
        r = Rotation.random(random_state=rng)
        quat_xyzw_to_matrix(r.as_quat(), R)
        assert np.allclose(R, r.as_matrix(), atol=1e-12)
        matrix_to_quat_xyzw(r.as_matrix(), qout)
        assert abs(abs(np.dot(qout, r.as_quat())) - 1.0) < 1e-12
        assert qout[3] >= 0


def test_compiled_log3_matches_pinocchio_including_near_0_and_pi():
    import pinocchio as pin

    from exoframe._kernels.newton import log3

    rng = np.random.default_rng(11)
    out = np.zeros(3)
    cases = [rng.normal(size=3) for _ in range(200)]
    for scale in (1e-9, 1e-6, 1e-4, 2e-3):  # tiny angles, around the series switch
        cases += [scale * v / np.linalg.norm(v) for v in rng.normal(size=(20, 3))]
    for dev in (1e-7, 1e-5, 5e-4, 2e-3):  # just below pi, around the near-pi switch
        cases += [(np.pi - dev) * v / np.linalg.norm(v) for v in rng.normal(size=(20, 3))]
    cases += [np.pi * np.eye(3)[k] for k in range(3)]
    for w in cases:
        if np.linalg.norm(w) > np.pi:
            w = w / np.linalg.norm(w) * (np.linalg.norm(w) % np.pi)
        R = pin.exp3(w)
        log3(R, out)
        np.testing.assert_allclose(pin.exp3(out), R, atol=1e-9)  # the same rotation
        assert np.linalg.norm(out) <= np.pi + 1e-12
        if np.linalg.norm(w) < np.pi - 1e-6:
            np.testing.assert_allclose(out, pin.log3(R), atol=1e-8)


def test_warm_start_clips_to_the_limits_and_restarts_mid_range_on_non_finite(arm):
    from exoframe._kernels.newton import Q_MAX, Q_MIN, ST_SIZE, Q, warm_start

    lo, hi = arm.q_min_rad, arm.q_max_rad
    joints, st = np.zeros((4, 7)), np.zeros(ST_SIZE)
    joints[Q_MIN], joints[Q_MAX] = lo, hi
    q = joints[Q]
    q_init = np.array([-9.0, 0.3, 9.0, -1.0, 0.0, 5.0, 0.1])
    warm_start(q_init, joints, st)
    np.testing.assert_array_equal(q, np.clip(q_init, lo, hi))
    assert np.isinf(st[:3]).all()
    for bad in (np.nan, np.inf, -np.inf):
        q_bad = q_init.copy()
        q_bad[4] = bad
        warm_start(q_bad, joints, st)
        np.testing.assert_array_equal(q, 0.5 * (lo + hi))


def test_a_new_arm_model_has_already_placed_its_frames(bullet):
    """from_urdf runs one FK (pinocchio's bindings resolve their overloads on the first call, ~0.6 ms, which
    would otherwise land in a paced loop's first tick, the slave's latch): a fresh model's frames already
    hold the neutral posture's end-effector pose, which pybullet's FK of the same URDF gives independently."""
    fresh = ArmModel.from_urdf(PANDA, JOINTS, "panda_grasptarget", "panda_link0",
                               locked_q={"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02})
    placed = fresh.data.oMf[fresh.ee_frame_id]
    pos, rot = bullet_fk(bullet, np.zeros(7))
    assert np.linalg.norm(pos) > 0.5  # not the identity pose of untouched data
    assert np.allclose(placed.translation, pos, atol=1e-6) and np.allclose(placed.rotation, rot, atol=1e-6)
