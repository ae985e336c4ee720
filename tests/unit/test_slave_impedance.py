"""The shared Cartesian impedance law (exoframe.slave_control): each piece against an independent computation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from exoframe.exceptions import ConfigError
from exoframe.slave_control import (
    PANDA_TORQUE_MAX_NM,
    STATUS_NONFINITE,
    STATUS_OK,
    STATUS_RATE_LIMITED,
    STATUS_TORQUE_LIMITED,
    CartesianImpedance,
    ImpedanceConfig,
    limit_torque,
    nullspace_project,
    pose_error,
)

RNG = np.random.default_rng(17)


def test_pose_error_is_the_rotation_vector_of_target_times_inverse_current():
    for _ in range(50):
        rc, rt = Rotation.random(random_state=RNG), Rotation.random(random_state=RNG)
        pc, pt = RNG.normal(size=3), RNG.normal(size=3)
        e = pose_error(pc, rc.as_quat(), pt, rt.as_quat())
        np.testing.assert_allclose(e[:3], pt - pc, atol=1e-12)
        np.testing.assert_allclose(e[3:], (rt * rc.inv()).as_rotvec(), atol=1e-9)
        # q and -q are the same orientation: the error must not jump by 2 pi
        np.testing.assert_allclose(pose_error(pc, -rc.as_quat(), pt, rt.as_quat())[3:], e[3:], atol=1e-9)
    # small angle: exactly the first-order rotation, no 0/0
    small = Rotation.from_rotvec([1e-14, 0.0, 0.0])
    np.testing.assert_allclose(pose_error(np.zeros(3), [0, 0, 0, 1.0], np.zeros(3), small.as_quat())[3:],
                               [1e-14, 0, 0], rtol=1e-6)


def test_nullspace_projection_exerts_no_end_effector_wrench_and_matches_the_pseudo_inverse():
    for _ in range(20):
        jac = RNG.normal(size=(6, 7))
        tau0 = RNG.normal(size=7)
        out = nullspace_project(jac, tau0, damping=0.0 + 1e-12)
        ref = (np.eye(7) - jac.T @ np.linalg.pinv(jac.T)) @ tau0
        np.testing.assert_allclose(out, ref, atol=1e-8)
        # a torque in the null space of J^T# produces zero wrench: (J J^T)^-1 J tau = 0
        np.testing.assert_allclose(jac @ out, 0.0, atol=1e-8)


def test_limit_torque_clamps_rate_then_magnitude():
    prev = np.array([0.0, 10.0, -86.0])
    tmax, rate = np.array([87.0, 87.0, 87.0]), np.array([1000.0] * 3)
    tau, st = limit_torque([5.0, 10.5, -95.0], prev, tmax, rate, 0.002)   # step 2 N m per 2 ms tick
    np.testing.assert_allclose(tau, [2.0, 10.5, -87.0])
    assert st == STATUS_RATE_LIMITED | STATUS_TORQUE_LIMITED
    tau, st = limit_torque([1.0, 9.0, -85.0], prev, tmax, rate, 0.002)
    np.testing.assert_allclose(tau, [1.0, 9.0, -85.0])
    assert st == STATUS_OK


@pytest.fixture(scope="module")
def arm(panda):
    from exoframe.kinematics import ArmModel

    return ArmModel.from_slave(panda)


def _fk_and_jacobian(arm, q):
    import pinocchio as pin

    m, d = arm.model, arm.data
    pin.forwardKinematics(m, d, q)
    pin.updateFramePlacements(m, d)
    pin.computeJointJacobians(m, d, q)
    base_inv = arm.base_pose.inverse()
    M = base_inv * d.oMf[arm.ee_frame_id]
    jw = pin.getFrameJacobian(m, d, arm.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
    R = base_inv.rotation
    jac = np.vstack([R @ jw[:3], R @ jw[3:]])
    return M.translation.copy(), Rotation.from_matrix(M.rotation).as_quat(), np.ascontiguousarray(jac)


def _law(**kw):
    base = dict(torque_max_nm=[1e6] * 7, torque_rate_max_nm_s=[1e9] * 7)
    base.update(kw)
    return CartesianImpedance(ImpedanceConfig(**base), 7, 0.001)


def test_task_torque_is_minus_the_gradient_of_the_spring_energy(arm, panda):
    """tau = J^T K e is the generalised force of V = 1/2 e'Ke (anisotropic translation, isotropic rotation:
    for the quaternion log the identity is exact), checked by central differences through pinocchio's FK."""
    kt, kr = np.array([300.0, 150.0, 50.0]), 12.0
    law = _law(translational_stiffness_n_m=kt.tolist(), rotational_stiffness_nm_rad=[kr] * 3,
               nullspace_stiffness_nm_rad=0.0)
    K = np.concatenate([kt, [kr] * 3])
    q0 = np.array(panda.q_start_rad, dtype=float)
    for _ in range(5):
        q = q0 + RNG.normal(scale=0.2, size=7)
        p, quat, jac = _fk_and_jacobian(arm, q)
        tgt_p = p + RNG.normal(scale=0.05, size=3)
        tgt_quat = (Rotation.from_rotvec(RNG.normal(scale=0.4, size=3)) * Rotation.from_quat(quat)).as_quat()

        def energy(qq):
            pp, qu, _ = _fk_and_jacobian(arm, qq)
            e = pose_error(pp, qu, tgt_p, tgt_quat)
            return 0.5 * e @ (K * e)

        h = 1e-6
        grad = np.array([(energy(q + h * np.eye(7)[i]) - energy(q - h * np.eye(7)[i])) / (2 * h) for i in range(7)])
        out = np.zeros(7)
        st = law.compute(q, np.zeros(7), p, quat, tgt_p, tgt_quat, q.copy(), jac, np.zeros(7), out)
        assert st == STATUS_OK
        np.testing.assert_allclose(out, -grad, rtol=1e-5, atol=1e-6)


def test_full_law_matches_the_formula_with_damping_nullspace_and_bias(arm, panda):
    cfg = dict(translational_stiffness_n_m=[200.0, 250.0, 300.0], rotational_stiffness_nm_rad=[10.0, 20.0, 30.0],
               damping_ratio=0.7, nullspace_stiffness_nm_rad=4.0)
    law = _law(**cfg)
    c = ImpedanceConfig(**cfg)
    K = np.array(c.translational_stiffness_n_m + c.rotational_stiffness_nm_rad)
    D = 2 * 0.7 * np.sqrt(K)
    q = np.array(panda.q_start_rad, dtype=float) + 0.1
    dq = RNG.normal(scale=0.3, size=7)
    p, quat, jac = _fk_and_jacobian(arm, q)
    tgt_p, tgt_quat = p + [0.02, -0.01, 0.03], Rotation.from_rotvec([0.1, 0, -0.05]).as_quat()
    q_post, bias = q + RNG.normal(scale=0.2, size=7), RNG.normal(size=7)
    out = np.zeros(7)
    law.compute(q, dq, p, quat, tgt_p, tgt_quat, q_post, jac, bias, out)
    e = np.concatenate([tgt_p - p, (Rotation.from_quat(tgt_quat) * Rotation.from_quat(quat).inv()).as_rotvec()])
    tau0 = 4.0 * (q_post - q) - 2 * np.sqrt(4.0) * dq
    # the law's projector is damped by NULLSPACE_DAMPING (1e-6 m^2) added to J J^T
    proj = np.eye(7) - jac.T @ np.linalg.solve(jac @ jac.T + 1e-6 * np.eye(6), jac)
    ref = jac.T @ (K * e - D * (jac @ dq)) + proj @ tau0 + bias
    np.testing.assert_allclose(out, ref, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(law.task_wrench6, K * e - D * (jac @ dq), rtol=1e-9)
    # with the target's joint rate, the damping acts on the velocity error J (dq_target - dq)
    law2 = _law(**cfg)
    dq_t = RNG.normal(scale=0.3, size=7)
    law2.compute(q, dq, p, quat, tgt_p, tgt_quat, q_post, jac, bias, out, dq_t)
    ref2 = jac.T @ (K * e + D * (jac @ (dq_t - dq))) + proj @ tau0 + bias
    np.testing.assert_allclose(out, ref2, rtol=1e-6, atol=1e-6)


def test_limits_nonfinite_inputs_and_bad_config():
    law = CartesianImpedance(ImpedanceConfig(), 7, 0.001)   # Panda datasheet limits
    jac = np.vstack([np.eye(6), np.zeros((1, 6))]).T.copy()
    z7, out = np.zeros(7), np.zeros(7)
    st = law.compute(z7, z7, np.zeros(3), np.array([0, 0, 0, 1.0]), np.array([10.0, 0, 0]),
                     np.array([0, 0, 0, 1.0]), z7, jac, z7, out)
    # 200 N/m x 10 m asks 2000 N m on joint 0: one 1 ms tick allows 1000 N m/s x 1 ms = 1 N m
    assert st & STATUS_RATE_LIMITED
    np.testing.assert_allclose(out[0], 1.0)
    law.reset(np.array(PANDA_TORQUE_MAX_NM) - 0.5)
    st = law.compute(z7, z7, np.zeros(3), np.array([0, 0, 0, 1.0]), np.array([10.0, 0, 0]),
                     np.array([0, 0, 0, 1.0]), z7, jac, z7, out)
    assert st & STATUS_TORQUE_LIMITED and out[0] == 87.0
    prev = out.copy()
    bad = z7.copy()
    bad[3] = np.nan
    st = law.compute(bad, z7, np.zeros(3), np.array([0, 0, 0, 1.0]), np.zeros(3), np.array([0, 0, 0, 1.0]),
                     z7, jac, z7, out)
    assert st == STATUS_NONFINITE and np.array_equal(out, prev)
    with pytest.raises(ConfigError, match="torque_max_nm has 7 entries; the arm has 6"):
        CartesianImpedance(ImpedanceConfig(), 6, 0.001)
    with pytest.raises(ValueError, match="translational_stiffness_n_m"):
        ImpedanceConfig(translational_stiffness_n_m=[-1.0, 0, 0])
    with pytest.raises(ValueError):
        ImpedanceConfig(unknown=1)
    with pytest.raises(TypeError, match="float64"):
        law.compute(z7.astype(np.float32), z7, np.zeros(3), np.array([0, 0, 0, 1.0]), np.zeros(3),
                    np.array([0, 0, 0, 1.0]), z7, jac, z7, out)


def test_compute_allocates_nothing_per_tick():
    import tracemalloc

    law = CartesianImpedance(ImpedanceConfig(), 7, 0.001)
    jac = RNG.normal(size=(6, 7))
    args = (np.zeros(7), np.zeros(7), np.zeros(3), np.array([0, 0, 0, 1.0]), np.ones(3), np.array([0, 0, 0, 1.0]),
            np.zeros(7), jac, np.zeros(7), np.zeros(7))
    law.compute(*args)
    tracemalloc.start()
    snap0 = tracemalloc.take_snapshot()
    for _ in range(2000):
        law.compute(*args)
    grown = sum(s.size_diff for s in tracemalloc.take_snapshot().compare_to(snap0, "filename") if s.size_diff > 0)
    tracemalloc.stop()
    assert grown < 4096


def test_status_bits_are_the_compiled_pass_s_and_import_loads_no_pass():
    """The public STATUS_* numbers are the compiled pass's own, and importing the public module loads none of
    its passes (a position-mode run never builds a law: ~30 ms of set-up)."""
    import subprocess
    import sys

    from exoframe._kernels import slave_impedance as k
    from exoframe.slave_control import impedance as pub

    for name in ("STATUS_OK", "STATUS_RATE_LIMITED", "STATUS_TORQUE_LIMITED", "STATUS_NONFINITE", "STATUS_SINGULAR"):
        assert getattr(pub, name) == getattr(k, name), name
    code = ("import sys; import exoframe.slave_control, exoframe.slave_control.impedance; "
            "print('exoframe._kernels.slave_impedance' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True).stdout.strip() == "False"
