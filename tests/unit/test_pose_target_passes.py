"""The compiled after-the-solve pass of the QP mappings, against numpy and scipy's rotation maths."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from exoframe._kernels.pose_mapping import SOLUTION_NONFINITE, SOLUTION_NOT_REACHED, SOLUTION_REACHED, accept_solution


def _pose(rotvec, p):
    t = np.eye(4)
    t[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    t[:3, 3] = p
    return t


@pytest.fixture
def case():
    rng = np.random.default_rng(11)
    q_full = rng.uniform(-2, 2, 16)
    idx = np.array([7, 8, 9, 10, 11, 12, 13], dtype=np.intp)
    return q_full, idx, np.zeros(7), rng.uniform(-2, 2, 7), np.zeros(7), np.zeros(2)


def test_gathers_the_joints_their_rate_and_the_residual(case):
    q_full, idx, q_out, q_prev, dq_out, res = case
    prev = q_prev.copy()
    t_target = _pose([0.1, -0.2, 0.3], [0.4, 0.1, 0.5])
    t_ee = _pose([0.1, -0.2, 0.3 + 0.02], [0.4 + 0.003, 0.1, 0.5 - 0.004])
    code = accept_solution(q_full, idx, t_ee, t_target, np.array([1e-2, 1e-1]), q_out, q_prev, 500.0, dq_out, res)
    assert code == SOLUTION_REACHED
    np.testing.assert_array_equal(q_out, q_full[idx])
    np.testing.assert_allclose(dq_out, (q_full[idx] - prev) * 500.0, rtol=1e-12)
    np.testing.assert_array_equal(q_prev, q_full[idx])  # the warm start moved on
    angle = (Rotation.from_matrix(t_ee[:3, :3]).inv() * Rotation.from_matrix(t_target[:3, :3])).magnitude()
    np.testing.assert_allclose(res, [0.005, angle], rtol=1e-9, atol=1e-12)
    tight = np.array([1e-3, 1e-1])  # 5 mm off: not reached under a 1 mm tolerance
    code = accept_solution(q_full, idx, t_ee, t_target, tight, q_out, q_prev, 500.0, dq_out, res)
    assert code == SOLUTION_NOT_REACHED


def test_a_non_finite_solution_writes_nothing(case):
    q_full, idx, q_out, q_prev, dq_out, res = case
    q_full[10] = np.nan
    before = (q_out.copy(), q_prev.copy(), dq_out.copy(), res.copy())
    code = accept_solution(q_full, idx, np.eye(4), np.eye(4), np.array([1.0, 1.0]), q_out, q_prev, 500.0, dq_out, res)
    assert code == SOLUTION_NONFINITE
    for a, b in zip((q_out, q_prev, dq_out, res), before):
        np.testing.assert_array_equal(a, b)


def test_an_index_outside_the_configuration_writes_nothing(case):
    q_full, idx, q_out, q_prev, dq_out, res = case
    before = (q_out.copy(), q_prev.copy(), dq_out.copy(), res.copy())
    for bad in (16, -1):
        idx[3] = bad
        code = accept_solution(q_full, idx, np.eye(4), np.eye(4), np.array([1.0, 1.0]), q_out, q_prev, 500.0,
                               dq_out, res)
        assert code == SOLUTION_NONFINITE
        for a, b in zip((q_out, q_prev, dq_out, res), before):
            np.testing.assert_array_equal(a, b)


def test_public_pose_residual_checks_its_arrays():
    from exoframe.kinds.pose_mapping import pose_residual

    t = _pose([0.0, 0.0, 0.3], [0.0, 0.0, 0.1])
    np.testing.assert_allclose(pose_residual(np.eye(4), t, np.zeros(2)), [0.1, 0.3], rtol=1e-12)
    for bad in (np.eye(3), np.eye(4, dtype=np.float32), [[1.0] * 4] * 4):
        with pytest.raises(TypeError, match="pose_residual"):
            pose_residual(bad, t, np.zeros(2))
