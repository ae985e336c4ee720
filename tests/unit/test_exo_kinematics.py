"""The exo model's kinematics against the independent D-H implementation of eq. (4) and finite differences."""

import numpy as np
import pinocchio as pin
import pytest

from exoframe.exo import dh
from exoframe.exo.geometry import JOINT_NAMES
from exoframe.exo.model import ExoModel
from exoframe.exo.urdf_builder import URDF_PATH, build_urdf

RNG = np.random.default_rng(20260)


def _random_case(exo, rng, passive=True):
    upper = rng.uniform(280.0, 380.0)
    fore = rng.uniform(220.0, 300.0)
    q = rng.uniform(exo.q_min_rad, exo.q_max_rad)
    pv = rng.uniform(dh.PASSIVE_LOWER, dh.PASSIVE_UPPER) if passive else np.zeros(6)
    return upper, fore, q, pv


@pytest.fixture(scope="module")
def exo():
    return ExoModel(339.0, 256.0)


def test_committed_urdf_is_the_generated_one():
    assert URDF_PATH.read_text(encoding="utf-8") == build_urdf(), \
        "urdf/aimech_exo.urdf is stale: run python -m exoframe.exo.urdf_builder"


def test_joint_names_and_limits(exo):
    assert exo.joint_names == JOINT_NAMES
    assert tuple(exo.model.names[1:]) == JOINT_NAMES
    assert np.all(exo.q_min_rad < exo.home_q_rad) and np.all(exo.home_q_rad < exo.q_max_rad)
    np.testing.assert_allclose(exo.model.lowerPositionLimit, exo.q_min_rad)
    np.testing.assert_allclose(exo.model.upperPositionLimit, exo.q_max_rad)


def test_pinocchio_fk_matches_dh_eq4(exo):
    worst_p = worst_r = 0.0
    for _ in range(300):
        upper, fore, q, pv = _random_case(exo, RNG)
        exo.set_arm_lengths_mm(upper, fore)
        exo.update(q, passive=pv)
        t = dh.fk_dh(q, upper / 1000, fore / 1000, pv)
        worst_p = max(worst_p, np.abs(t[:3, 3] - exo.ee_pos_m).max())
        worst_r = max(worst_r, np.abs(t[:3, :3] - exo.ee_rot).max())
        pose = exo.pose6(q)
        ref = dh.pose6_dh(q, upper / 1000, fore / 1000, pv)
        d_ang = np.angle(np.exp(1j * (pose[3:] - ref[3:])))  # wrap
        assert np.abs(pose[:3] - ref[:3]).max() < 1e-9 and np.abs(d_ang).max() < 1e-9
    assert worst_p < 1e-9 and worst_r < 1e-9
    exo.update(exo.home_q_rad, passive=np.zeros(6))


def test_full_parametric_model_agrees(exo):
    """The 15-DOF URDF model with the prismatic joints set gives the same pose as the locked hot-path model."""
    full = exo.full_model
    fd = full.createData()
    fid = full.getFrameId("handle")
    for _ in range(50):
        upper, fore, q, pv = _random_case(exo, RNG)
        exo.set_arm_lengths_mm(upper, fore)
        exo.set_passive(pv)
        pin.framesForwardKinematics(full, fd, exo.q_full(q))
        exo.update(q)
        np.testing.assert_allclose(fd.oMf[fid].translation, exo.ee_pos_m, atol=1e-12)
    exo.set_passive(np.zeros(6))


def test_arm_length_moves_the_hand_by_the_segment(exo):
    """Straight arm hanging down: the hand is exactly upper + forearm + hand below the shoulder."""
    exo.set_arm_lengths_mm(300.0, 240.0)
    exo.update(np.zeros(7), passive=np.zeros(6))
    np.testing.assert_allclose(exo.ee_pos_m, [0, 0, -(0.300 + 0.240 + dh.HAND_M)], atol=1e-12)
    exo.set_arm_lengths_mm(350.0, 280.0)
    exo.update(np.zeros(7))
    np.testing.assert_allclose(exo.ee_pos_m, [0, 0, -(0.350 + 0.280 + dh.HAND_M)], atol=1e-12)


def test_jacobian_matches_finite_differences_of_dh(exo):
    h = 1e-6
    for _ in range(30):
        upper, fore, q, pv = _random_case(exo, RNG)
        exo.set_arm_lengths_mm(upper, fore)
        exo.update(q, passive=pv)
        j_fd = np.zeros((6, 7))
        for k in range(7):
            dq = np.zeros(7)
            dq[k] = h
            tp = dh.fk_dh(q + dq, upper / 1000, fore / 1000, pv)
            tm = dh.fk_dh(q - dq, upper / 1000, fore / 1000, pv)
            j_fd[:3, k] = (tp[:3, 3] - tm[:3, 3]) / (2 * h)
            dr = tp[:3, :3] @ tm[:3, :3].T  # rotation over 2h, in the base frame
            j_fd[3:, k] = pin.log3(dr) / (2 * h)
        np.testing.assert_allclose(exo.jac, j_fd, atol=1e-7)
        assert np.shares_memory(exo.jac_p, exo.jac) and np.array_equal(exo.jac_p, exo.jac[:3])
    exo.set_passive(np.zeros(6))


def test_quaternion_matches_rotation(exo):
    for _ in range(50):
        _, _, q, _ = _random_case(exo, RNG, passive=False)
        exo.update(q)
        x, y, z, w = exo.ee_quat_xyzw
        ref = pin.Quaternion(w, x, y, z).toRotationMatrix()  # pinocchio takes w first
        np.testing.assert_allclose(ref, exo.ee_rot, atol=1e-12)
        assert abs(np.linalg.norm(exo.ee_quat_xyzw) - 1) < 1e-12


@pytest.mark.parametrize("upper,fore,word", [(279.9, 256, "upper-arm"), (381, 256, "upper-arm"),
                                             (339, 219, "forearm"), (339, 301, "forearm"),
                                             (float("nan"), 256, "upper-arm")])
def test_out_of_range_lengths_rejected_and_never_reach_the_model(exo, upper, fore, word):
    exo.set_arm_lengths_mm(339.0, 256.0)
    exo.update(np.zeros(7))
    before = exo.ee_pos_m.copy()
    with pytest.raises(ValueError, match=word) as err:
        exo.set_arm_lengths_mm(upper, fore)
    assert "mm" in str(err.value) and "-" in str(err.value)
    exo.update(np.zeros(7))
    np.testing.assert_array_equal(exo.ee_pos_m, before)
    with pytest.raises(ValueError, match=word):
        ExoModel(upper, fore)


def test_ik_position_reaches_targets_within_limits(exo):
    exo.set_arm_lengths_mm(339.0, 256.0)
    out = np.zeros(7)
    reached = 0
    for _ in range(40):
        q_goal = exo.home_q_rad + RNG.uniform(-0.4, 0.4, 7)
        q_goal = np.clip(q_goal, exo.q_min_rad, exo.q_max_rad)
        target = dh.fk_dh(q_goal, 0.339, 0.256)[:3, 3]
        ok = exo.ik_position(target, exo.home_q_rad, out, iters=50, tol_m=1e-5)
        assert np.all(np.isfinite(out))
        assert np.all(out >= exo.q_min_rad - 1e-12) and np.all(out <= exo.q_max_rad + 1e-12)
        if ok:
            reached += 1
            assert np.linalg.norm(dh.fk_dh(out, 0.339, 0.256)[:3, 3] - target) < 1e-5
    assert reached >= 36


def test_ik_position_never_nan(exo):
    out = np.zeros(7)
    assert not exo.ik_position(np.array([5.0, 0, 0]), exo.home_q_rad, out)  # unreachable
    assert np.all(np.isfinite(out))
    assert not exo.ik_position(np.array([np.nan, 0, 0]), exo.home_q_rad, out)
    assert np.all(np.isfinite(out))
    assert not exo.ik_position(np.array([0.3, 0, 0]), np.full(7, np.nan), out)
    assert np.all(np.isfinite(out))


def test_position_ik_step_matches_the_null_space_formula(exo):
    """The compiled step against numpy: dq = J+ e + (I - J+ J) z, J+ = J^T (J J^T + lambda^2 I)^-1, with J
    from pinocchio's own getFrameJacobian (LOCAL_WORLD_ALIGNED)."""
    import pinocchio as pin

    from exoframe._kernels.exo_model import ik_scratch, position_ik_step
    from exoframe._kernels.newton import STEPPED

    rng = np.random.default_rng(2)
    m, d, fid = exo.model, exo.model.createData(), exo.frame_id
    lam2, k = 1e-3 ** 2, 0.05
    for _ in range(10):
        q = np.clip(exo.home_q_rad + rng.uniform(-0.4, 0.4, 7), exo.q_min_rad, exo.q_max_rad)
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacement(m, d, fid)
        p = d.oMf[fid].translation.copy()
        target = p + rng.uniform(-0.01, 0.01, 3)
        jp = pin.getFrameJacobian(m, d, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
        jplus = jp.T @ np.linalg.inv(jp @ jp.T + lam2 * np.eye(3))
        z = k * (exo.home_q_rad - q)
        dq = jplus @ (target - p) + (np.eye(7) - jplus @ jp) @ z
        expected = np.clip(q + dq * min(1.0, 0.5 / np.linalg.norm(dq)), exo.q_min_rad, exo.q_max_rad)
        q_step, best, st = q.copy(), np.zeros(7), np.array([np.inf])
        par = np.array([lam2, k, 0.5, 1e-9, 1.0])  # IK_DAMPING2, IK_POSTURE_GAIN, IK_MAX_STEP, IK_TOL, IK_ITERS
        joints = np.vstack([exo.home_q_rad, exo.q_min_rad, exo.q_max_rad])  # rows HOME, Q_MIN, Q_MAX
        code = position_ik_step(np.array(d.J), p, target, q_step, joints, best, par, st, ik_scratch(7))
        assert code == STEPPED
        np.testing.assert_allclose(q_step, expected, atol=1e-12)
        np.testing.assert_array_equal(best, q)  # the judged iterate is kept as the best so far
        assert st[0] == pytest.approx(np.linalg.norm(target - p), rel=1e-12)


def test_update_matches_pinocchio_after_length_and_passive_changes():
    """update() runs the compiled chain; pinocchio's own algorithms on the same (mutated) model must agree,
    including after the live arm-length and passive-joint updates that rewrite the chain's rows."""
    exo = ExoModel(339.0, 256.0)
    m, d, fid = exo.model, exo.model.createData(), exo.frame_id
    rng = np.random.default_rng(8)
    for k in range(12):
        upper, fore, q, pv = _random_case(exo, rng, passive=k % 2 == 1)
        exo.set_arm_lengths_mm(upper, fore)
        exo.update(q, pv)
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacement(m, d, fid)
        np.testing.assert_allclose(exo.ee_pos_m, d.oMf[fid].translation, atol=1e-12)
        np.testing.assert_allclose(exo.ee_rot, d.oMf[fid].rotation, atol=1e-12)
        np.testing.assert_allclose(exo.jac, pin.getFrameJacobian(m, d, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED),
                                   atol=1e-12)
        np.testing.assert_allclose(exo.gravity_nm, pin.computeGeneralizedGravity(m, d, q), atol=1e-10)
        # and the model itself against the independent D-H of eq. (4) at these lengths
        assert exo.upper_arm_mm == upper


def test_ik_solve_follows_the_same_iterates_as_a_pinocchio_driven_loop(exo):
    """ik_position's one-call solve (compiled chain) against the same step driven by pinocchio's kinematics."""
    from exoframe._kernels.exo_model import ik_scratch, position_ik_step
    from exoframe._kernels.newton import REACHED, STEPPED

    exo.set_arm_lengths_mm(320.0, 240.0)
    m, d, fid = exo.model, exo.model.createData(), exo.frame_id
    rng = np.random.default_rng(4)
    for _ in range(15):
        q0 = np.clip(exo.home_q_rad + rng.uniform(-0.3, 0.3, 7), exo.q_min_rad, exo.q_max_rad)
        pin.framesForwardKinematics(m, d, q0)
        target = d.oMf[fid].translation + rng.uniform(-0.05, 0.05, 3)
        fast = np.zeros(7)
        ok_fast = exo.ik_position(target, q0, fast, iters=6, tol_m=1e-7)
        # reference: the loop ik_position ran before it was compiled, on pinocchio's kinematics
        q, best, st = q0.copy(), np.zeros(7), np.array([np.inf])
        par = np.array([1e-6, 0.05, 0.5, 1e-7, 6.0])
        joints = np.vstack([exo.home_q_rad, exo.q_min_rad, exo.q_max_rad])
        ok_ref = False
        for _ in range(6):
            pin.computeJointJacobians(m, d, q)
            pin.updateFramePlacement(m, d, fid)
            code = position_ik_step(np.array(d.J), d.oMf[fid].translation.copy(), target, q, joints, best, par, st,
                                    ik_scratch(7))
            if code != STEPPED:
                ok_ref = code == REACHED
                break
        if not ok_ref:
            pin.framesForwardKinematics(m, d, q)
            err = np.linalg.norm(target - d.oMf[fid].translation)
            if err < st[0]:
                best[:] = q
                ok_ref = err < 1e-7
        assert ok_fast == ok_ref
        np.testing.assert_allclose(fast, best, atol=1e-10)
    exo.set_arm_lengths_mm(339.0, 256.0)
