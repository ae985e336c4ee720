"""The compiled position-command pass against numpy's clip."""

import numpy as np
import pytest

from exoframe_pybullet.position_command import position_command


def test_clips_both_vectors_and_shifts_the_target_back_one_step():
    rng = np.random.default_rng(7)
    lo, hi, vm = -rng.uniform(1, 3, 7), rng.uniform(1, 3, 7), rng.uniform(0.5, 2, 7)
    q, dq = rng.uniform(-4, 4, 7), rng.uniform(-3, 3, 7)
    q_cmd, dq_cmd, q_t = np.zeros(7), np.zeros(7), np.zeros(7)
    position_command(q, dq, lo, hi, vm, 0.002, q_cmd, dq_cmd, q_t)
    np.testing.assert_array_equal(q_cmd, np.clip(q, lo, hi))
    np.testing.assert_array_equal(dq_cmd, np.clip(dq, -vm, vm))
    np.testing.assert_allclose(q_t, q_cmd - 0.002 * dq_cmd, rtol=0, atol=1e-15)
    assert (q_cmd != q).any() and (dq_cmd != dq).any()  # the draw exercises both clips


def test_a_wrong_dtype_is_a_type_error_not_a_silent_recompile():
    z = np.zeros(7)
    with pytest.raises(TypeError):
        position_command(np.zeros(7, dtype=np.float32), z, z, z, z, 0.002, z, z, z)
