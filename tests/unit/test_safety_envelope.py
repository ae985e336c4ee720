"""Master envelope: torque bound, energy cut-off and damping above the motion limits."""

import math

import numpy as np
import pytest

from exoframe.exo.geometry import MOTOR_PEAK_NM
from exoframe.profile import DEFAULT_PHYSIOLOGICAL_MAX_NM, new_profile, update_profile
from exoframe.safety import master_envelope as ME
from exoframe.safety.master_envelope import MasterEnvelope

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")

DT = 0.001


def env(**limits):
    p = new_profile("t")
    if limits:
        p = update_profile(p, limits=limits)
    return MasterEnvelope(p, DT)


def test_torque_bound_is_80_percent_of_physiological_or_motor_peak():
    e = env()
    expected = [min(0.8 * a, b) for a, b in zip(DEFAULT_PHYSIOLOGICAL_MAX_NM, MOTOR_PEAK_NM)]
    assert e.tau_max_nm.tolist() == pytest.approx(expected)
    # a profile can lower a joint's maximum
    low = list(DEFAULT_PHYSIOLOGICAL_MAX_NM)
    low[3] = 10.0
    assert env(physiological_max_nm=low).tau_max_nm[3] == pytest.approx(8.0)


def test_clips_torque_and_passes_small_requests_unchanged():
    e = env()
    q = np.zeros(7)
    dq = np.zeros(7)
    small = 0.5 * e.tau_max_nm * np.array([1, -1, 1, -1, 1, -1, 1])
    out = np.zeros(7)
    assert e.apply(q, dq, small, out) == ME.OK
    assert np.array_equal(out, small)
    big = 10 * small
    st = e.apply(q, dq, big, out)
    assert st & ME.TORQUE_CLIPPED
    assert np.allclose(np.abs(out), e.tau_max_nm) and np.all(np.sign(out) == np.sign(big))


def test_nonfinite_torque_entry_zeroed_and_nonfinite_state_gives_zero_torque():
    e = env()
    tau = np.ones(7)
    tau[2] = np.nan
    tau[4] = -np.inf
    out = np.full(7, 9.0)
    st = e.apply(np.zeros(7), np.zeros(7), tau, out)
    assert st & ME.NONFINITE_TORQUE and out[2] == 0.0 and out[4] == 0.0 and out[0] == 1.0
    dq = np.zeros(7)
    dq[6] = np.nan
    assert e.apply(np.zeros(7), dq, np.ones(7), out) == ME.NONFINITE_STATE
    assert np.all(out == 0.0)


def test_above_speed_limit_no_positive_work_and_damping():
    e = env()
    v = math.radians(150)  # above 120 deg/s
    dq = np.full(7, v)
    e.reset(dq)  # steady speed: no acceleration
    tau = 0.5 * e.tau_max_nm  # pushes along the motion
    out = np.zeros(7)
    st = e.apply(np.zeros(7), dq, tau, out)
    assert st & ME.SPEED_LIMIT and not st & ME.ACCEL_LIMIT
    # the positive-work part is gone; what is left is the damping, clipped to the envelope
    expected = np.maximum(-e.kd_nm_s_per_rad * v, -e.tau_max_nm)
    assert np.allclose(out, expected)
    assert np.all(out * dq < 0)  # power into the joint is negative: the exo only removes energy
    # a torque opposing the motion (braking) is kept and the damping is added to it
    out2 = np.zeros(7)
    e.apply(np.zeros(7), dq, -0.2 * e.tau_max_nm, out2)
    assert np.allclose(out2, np.maximum(-0.2 * e.tau_max_nm - e.kd_nm_s_per_rad * v, -e.tau_max_nm))


def test_ramp_below_limit_is_continuous():
    e = env()
    soft = 0.8 * math.radians(120)
    outs = []
    for v in (soft - 1e-6, soft + 1e-6):
        dq = np.full(7, v)
        e.reset(dq)
        out = np.zeros(7)
        e.apply(np.zeros(7), dq, 0.3 * e.tau_max_nm, out)
        outs.append(out.copy())
    assert np.allclose(outs[0], outs[1], atol=1e-3)


def test_acceleration_estimate_and_limit():
    e = env()
    out = np.zeros(7)
    tau = 0.3 * e.tau_max_nm
    # accelerate at 10 rad/s^2 from rest (to 1 rad/s, under the speed ramp): the filtered estimate must
    # converge to 10 and trip the limit
    dq = np.zeros(7)
    e.reset(dq)
    st = 0
    for k in range(100):
        dq[:] = 10.0 * (k + 1) * DT
        st = e.apply(np.zeros(7), dq, tau, out)
    assert e.ddq_est_rad_s2 == pytest.approx(np.full(7, 10.0), rel=1e-3)
    assert st & ME.ACCEL_LIMIT
    # torque pushing along the acceleration is removed; only damping (opposing dq) remains
    assert np.all(out <= 0) and np.all(out < 0)
    # at constant speed below the soft limit the estimate decays and the request passes again
    for _ in range(300):
        e.apply(np.zeros(7), dq, tau, out)
    assert abs(e.ddq_est_rad_s2).max() < 0.1
    assert np.allclose(out, tau)


def test_safe_torque_is_gravity_plus_damping_within_envelope():
    e = env()
    dq = np.full(7, 1.0)
    g = np.array([100.0, 5, 1, 2, 0.1, 0.1, 0.1])
    out = np.zeros(7)
    e.safe_torque(dq, g, out, gravity_comp=False)
    assert np.allclose(out, -e.kd_safe_nm_s_per_rad * dq)
    e.safe_torque(dq, g, out, gravity_comp=True)
    assert np.allclose(out, np.clip(g - e.kd_safe_nm_s_per_rad * dq, -e.tau_max_nm, e.tau_max_nm))
    assert out[0] == e.tau_max_nm[0]
    g[1] = np.nan
    e.safe_torque(dq, g, out, gravity_comp=True)
    assert np.allclose(out, -e.kd_safe_nm_s_per_rad * dq)
