"""The compiled revolute chain against pinocchio on the same models, and against finite differences; the
one-call Newton solve against the pinocchio-driven loop."""

import numpy as np
import pytest

from exoframe._kernels.chain import chain_gravity, chain_kinematics
from exoframe.kinematics.arm_model import ArmModel
from exoframe.kinematics.chain import chain_from_arm, chain_inertials
from exoframe.kinematics.newton import DampedNewtonIK

pytest.importorskip("exoframe_pybullet")

ROBOTS = ("panda", "kuka_iiwa", "xarm")


def _arm(robot):
    from exoframe.kinds.slave import SlaveContext
    from exoframe_pybullet.slave import PybulletSlave

    s = PybulletSlave(PybulletSlave.Config(robot=robot), SlaveContext(dt_s=0.002))
    try:
        arm = ArmModel.from_slave(s)
        arm.q_ready = s.q_start_rad.copy()  # the robot's start pose: away from singularities
        return arm
    finally:
        s.close()


@pytest.fixture(scope="module", params=ROBOTS)
def arm(request):
    return _arm(request.param)


def _chain_eval(chain, q):
    n = q.shape[0]
    jw, p, rot = np.zeros((6, n)), np.zeros(3), np.zeros((3, 3))
    chain_kinematics(chain, q, jw, p, rot)
    return jw, p, rot


def test_matches_pinocchio_kinematics_and_jacobians(arm):
    import pinocchio as pin

    chain = chain_from_arm(arm)
    assert chain is not None
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(arm.q_min_rad, arm.q_max_rad)
        jw, p, rot = _chain_eval(chain, q)
        pin.computeJointJacobians(arm.model, arm.data, q)
        pin.updateFramePlacement(arm.model, arm.data, arm.ee_frame_id)
        placement = arm.data.oMf[arm.ee_frame_id]
        np.testing.assert_allclose(p, placement.translation, atol=1e-12)
        np.testing.assert_allclose(rot, placement.rotation, atol=1e-12)
        np.testing.assert_allclose(jw, arm.data.J, atol=1e-12)


def test_jacobian_matches_finite_differences_of_its_own_forward_kinematics(arm):
    """Independent of pinocchio: column i moves the end-effector point by (v + w x p) dq_i and turns it by w dq_i."""
    from scipy.spatial.transform import Rotation

    chain = chain_from_arm(arm)
    q = 0.5 * (arm.q_min_rad + arm.q_max_rad) + 0.3
    jw, p, rot = _chain_eval(chain, q)
    h = 1e-6
    for i in range(q.shape[0]):
        dq = np.zeros_like(q)
        dq[i] = h
        _, p_plus, r_plus = _chain_eval(chain, q + dq)
        _, p_minus, r_minus = _chain_eval(chain, q - dq)
        lin = (p_plus - p_minus) / (2 * h)
        ang = Rotation.from_matrix(r_plus @ r_minus.T).as_rotvec() / (2 * h)
        np.testing.assert_allclose(lin, jw[:3, i] + np.cross(jw[3:, i], p), atol=1e-7)
        np.testing.assert_allclose(ang, jw[3:, i], atol=1e-7)


def _gravity(arm, chain, q):
    tau = np.zeros(q.shape[0])
    chain_gravity(chain, chain_inertials(arm.model), np.array(arm.model.gravity.linear), q,
                  np.zeros((q.shape[0], 9)), tau)
    return tau


def test_gravity_matches_pinocchio(arm):
    import pinocchio as pin

    chain = chain_from_arm(arm)
    data = arm.model.createData()
    rng = np.random.default_rng(11)
    for _ in range(20):
        q = rng.uniform(arm.q_min_rad, arm.q_max_rad)
        ref = pin.computeGeneralizedGravity(arm.model, data, q)
        assert np.abs(ref).max() > 1.0  # a real load, not a trivially zero case
        np.testing.assert_allclose(_gravity(arm, chain, q), ref, atol=1e-10)


def test_gravity_is_the_gradient_of_the_potential_energy(arm):
    """Independent of pinocchio's dynamics: V(q) = -sum m_k g . c_k(q) from pinocchio's body placements,
    differentiated numerically."""
    import pinocchio as pin

    chain = chain_from_arm(arm)
    m, d = arm.model, arm.model.createData()
    g = np.array(m.gravity.linear)

    def potential(q):
        pin.forwardKinematics(m, d, q)
        return -sum(m.inertias[i].mass * g @ d.oMi[i].act(m.inertias[i].lever) for i in range(1, m.njoints))

    q = 0.5 * (arm.q_min_rad + arm.q_max_rad) + 0.2
    h = 1e-6
    fd = np.array([(potential(q + h * e) - potential(q - h * e)) / (2 * h) for e in np.eye(q.shape[0])])
    np.testing.assert_allclose(_gravity(arm, chain, q), fd, atol=1e-6)


def test_one_call_solve_equals_the_pinocchio_driven_loop(arm):
    fast = DampedNewtonIK(arm, max_iter=10)
    ref = DampedNewtonIK(arm, max_iter=10, compiled_chain=False)
    assert fast._chain is not None and ref._chain is None
    q = arm.q_ready
    p0, r0 = arm.fk(q)
    q_fast, q_ref = q.copy(), q.copy()
    for k in range(200):  # a figure-eight of the end-effector, warm-started as in teleoperation
        t = 0.002 * k
        target = p0 + [0.0, 0.05 * np.sin(np.pi * t), 0.025 * np.sin(2 * np.pi * t)]
        a = fast.solve(target, r0, q_fast, q_fast)
        b = ref.solve(target, r0, q_ref, q_ref)
        assert a == b and fast.iterations == ref.iterations
        np.testing.assert_allclose(q_fast, q_ref, atol=1e-10)
        assert fast.residual_m == pytest.approx(ref.residual_m, abs=1e-12)
    # an unreachable target: both end at the cap with the same best iterate
    far = p0 + [3.0, 0.0, 0.0]
    assert not fast.solve(far, r0, q, q_fast) and not ref.solve(far, r0, q, q_ref)
    assert fast.iterations == ref.iterations == 10
    # (stretched out, near the singularity: the 1e-16 differences of the two kinematics grow per step)
    np.testing.assert_allclose(q_fast, q_ref, atol=1e-6)


PRISMATIC_URDF = """<robot name="slider">
  <link name="base"/><link name="l1"/><link name="l2"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="j2" type="prismatic"><parent link="l1"/><child link="l2"/><origin xyz="0.2 0 0"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="0.3" effort="1" velocity="1"/></joint>
</robot>"""


def test_a_chain_with_a_prismatic_joint_is_left_to_pinocchio(tmp_path):
    urdf = tmp_path / "slider.urdf"
    urdf.write_text(PRISMATIC_URDF)
    arm = ArmModel.from_urdf(str(urdf), ["j1", "j2"], "l2")
    assert chain_from_arm(arm) is None
    ik = DampedNewtonIK(arm, orientation=False)
    assert ik._chain is None
    out = np.zeros(2)
    target = np.array([0.0, 0.35, 0.1])  # j1 = pi/2, j2 = 0.15
    assert ik.solve(target, np.eye(3), np.array([1.2, 0.05]), out)
    np.testing.assert_allclose(out, [np.pi / 2, 0.15], atol=1e-4)


def test_chain_pose_in_the_base_frame_matches_the_arms_fk_called_or_bound(arm):
    """The public ChainPose (what the pybullet plugin reports its pose with) on the chain re-rooted in the
    arm's base frame against pinocchio's FK (ArmModel.fk); the bound call reads q in place."""
    from scipy.spatial.transform import Rotation

    from exoframe.kinematics import ChainPose, chain_in_frame

    pose = ChainPose(chain_in_frame(chain_from_arm(arm), arm.base_pose))
    assert pose.n == arm.n_dof
    q, pos, quat = np.zeros(arm.n_dof), np.zeros(3), np.zeros(4)
    bound_pos, bound_quat = np.zeros(3), np.zeros(4)
    update = pose.bind(q, bound_pos, bound_quat)
    rng = np.random.default_rng(5)
    for _ in range(5):
        q[:] = rng.uniform(arm.q_min_rad, arm.q_max_rad)
        p_ref, r_ref = arm.fk(q)
        pose(q, pos, quat)
        update()
        np.testing.assert_allclose(pos, p_ref, atol=1e-12)
        np.testing.assert_allclose(Rotation.from_quat(quat).as_matrix(), r_ref, atol=1e-12)
        assert quat[3] >= 0.0
        np.testing.assert_array_equal(bound_pos, pos)
        np.testing.assert_array_equal(bound_quat, quat)


def test_chain_pose_refuses_arrays_it_cannot_take(arm):
    from exoframe.kinematics import ChainPose

    chain = chain_from_arm(arm)
    pose = ChainPose(chain)
    n = arm.n_dof
    good = (np.zeros(n), np.zeros(3), np.zeros(4))
    for bad in ((np.zeros(n, dtype=np.float32), good[1], good[2]), (np.zeros(n + 1), good[1], good[2]),
                (good[0], np.zeros(4), good[2]), (good[0], good[1], [0.0, 0.0, 0.0, 1.0])):
        with pytest.raises(TypeError, match="ChainPose takes float64"):
            pose(*bad)
        with pytest.raises(TypeError, match="ChainPose takes float64"):
            pose.bind(*bad)
    with pytest.raises(ValueError, match="4 n \\+ 3, 4"):
        ChainPose(chain[:-1])
    with pytest.raises(TypeError, match="float64"):
        ChainPose(chain.astype(np.float32))
