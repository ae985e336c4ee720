"""The named rows and entries of the compiled passes' arrays (exoframe._kernels) hold what their names say:
each public class lays its constants out by the pass's names, so a reordered row would show here first."""

import math

import numpy as np
import pytest

from exoframe.safety.config import JamSafety


def test_master_envelope_rows():
    from exoframe._kernels import master_envelope as K
    from exoframe.profile import new_profile
    from exoframe.safety.master_envelope import MasterEnvelope

    env = MasterEnvelope(new_profile("t"), 0.001)
    for row, attr in ((K.TAU_MAX, "tau_max_nm"), (K.DQ_MAX, "dq_max_rad_s"), (K.DQ_SOFT, "dq_soft_rad_s"),
                      (K.DDQ_MAX, "ddq_max_rad_s2"), (K.DDQ_SOFT, "ddq_soft_rad_s2"), (K.KD, "kd_nm_s_per_rad")):
        np.testing.assert_array_equal(env._par[row], getattr(env, attr))
    np.testing.assert_allclose(env._par[K.INV_DQ_BAND] * (env.dq_max_rad_s - env.dq_soft_rad_s), 1.0)
    np.testing.assert_allclose(env._par[K.INV_DDQ_BAND] * (env.ddq_max_rad_s2 - env.ddq_soft_rad_s2), 1.0)
    assert env._par.shape[0] == K.PAR_ROWS
    # the filter state: the acceleration estimate's view is the DDQ_EST row
    env.reset(np.full(7, 0.1))
    np.testing.assert_array_equal(env._state[K.DQ_PREV], 0.1)
    assert np.shares_memory(env._ddq, env._state[K.DDQ_EST])
    assert np.shares_memory(env._w_v, env._state[K.W_V]) and np.shares_memory(env._w_a, env._state[K.W_A])
    np.testing.assert_array_equal(env._hist, 0.1)  # the fit window starts at the reset speed
    # the fit's weights: the slope of a line through the window (newest first) is exact for a ramp
    ramp = 3.0 - 2.5 * env.dt_s * np.arange(env.accel_window_n)  # dq(t - k dt) for ddq = 2.5 rad/s^2
    assert float(env._coef @ ramp) == pytest.approx(2.5, rel=1e-12)
    assert float(env._coef.sum()) == pytest.approx(0.0, abs=1e-9)


def test_sensor_check_entries():
    from exoframe._kernels import sensor_check as K
    from exoframe.safety.sensor_check import MasterSensorCheck

    chk = MasterSensorCheck(-np.ones(7), np.ones(7), 0.002, margin_rad=0.1, dq_impossible_rad_s=20.0,
                            arm_jump_max_m=0.004)
    assert chk._par.shape == (K.PAR_SIZE,)
    assert (chk._par[K.SPEED_MAX], chk._par[K.STEP_MAX], chk._par[K.ARM_JUMP_MAX]) == (20.0, 20.0 * 0.002, 0.004)
    np.testing.assert_allclose(chk._lim[K.LO, :7], -1.1)
    np.testing.assert_allclose(chk._lim[K.HI, :7], 1.1)


def test_jam_table():
    from exoframe._kernels import jam as K
    from exoframe.safety.jam import JamDetector

    cfg = JamSafety()
    jam = JamDetector(np.full(7, 10.0), cfg)
    np.testing.assert_allclose(jam._joints[K.TORQUE_HIGH], cfg.torque_fraction * 10.0)
    np.testing.assert_allclose(jam._joints[K.MISMATCH_NM], cfg.mismatch_fraction * 10.0)
    assert np.isnan(jam._joints[[K.STALL_START, K.MISMATCH_START]]).all()
    assert jam._sc[K.STALL_TIME] == cfg.stall_time_s and jam._sc[K.MISMATCH_TIME] == cfg.mismatch_time_s
    assert jam._sc[K.STILL_SPEED] == pytest.approx(math.radians(cfg.still_speed_deg_s))
    assert jam._sc[K.TRACKING_ERROR] == pytest.approx(math.radians(cfg.tracking_error_deg))


def test_slave_filter_rows():
    from exoframe._kernels import slave_filter as K
    from exoframe.safety.slave_filter import SlaveMotionFilter

    lo, hi = -np.ones(3), np.ones(3)
    f = SlaveMotionFilter(3, lo, hi, 2.0, 8.0, 4000.0, 0.001, kinematics=lambda q, j, p: None,
                          ee_speed_max_m_s=0.2, workspace_min_m=[-1, -2, -3], workspace_max_m=[1, 2, 3],
                          barrier_gain_per_s=5.0)
    np.testing.assert_array_equal(f._par[K.Q_MIN], lo)
    np.testing.assert_array_equal(f._par[K.Q_MAX], hi)
    np.testing.assert_array_equal(f._par[K.DQ_MAX], 2.0)
    np.testing.assert_array_equal(f._par[K.TWO_AB], 8.0)  # 2 a_b, a_b = a_max / 2
    np.testing.assert_allclose(f._par[K.JERK_RAMP], 8.0 / 4000.0)
    np.testing.assert_allclose(f._par[K.INV_2J], 0.5 / 4000.0)
    np.testing.assert_array_equal(f._box[K.BOX_MIN], [-1, -2, -3])
    np.testing.assert_array_equal(f._box[K.BOX_MAX], [1, 2, 3])
    assert f._sc[K.INV_DT] == pytest.approx(1000.0) and f._sc[K.BARRIER_GAIN] == 5.0
    assert f._sc[K.C_NOMINAL] == pytest.approx(0.95 * 0.2) and f._sc[K.RETURN_SPEED] == pytest.approx(0.1)
    assert f._flags == K.CARTESIAN | K.HAS_BOX
    assert np.shares_memory(f.v_qp, f._w[K.V])


def test_exo_ik_joint_table():
    from exoframe._kernels import exo_model as K
    from exoframe.exo.model import HOME_Q_RAD, ExoModel
    from exoframe.exo.urdf_builder import Q_MAX_RAD, Q_MIN_RAD

    exo = ExoModel(339.0, 256.0)
    np.testing.assert_array_equal(exo._ik_joints[K.HOME], HOME_Q_RAD)
    np.testing.assert_array_equal(exo._ik_joints[K.Q_MIN], Q_MIN_RAD)
    np.testing.assert_array_equal(exo._ik_joints[K.Q_MAX], Q_MAX_RAD)
    assert exo.q_min_rad.base is exo._ik_joints  # the attributes are the table's rows
