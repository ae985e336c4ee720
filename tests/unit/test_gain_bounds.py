"""Gains bounded by what the sampled master law is stable with (exoframe.safety.gain_bounds), checked against
the closed form (the loop's eigenvalues) and by property tests of the law + envelope."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from exoframe.control.impedance import impedance_torque_into
from exoframe.profile import ProfileError, load_profile, profile_from_dict
from exoframe.safety.gain_bounds import (
    MIN_EFFECTIVE_INERTIA_KG_M2,
    PROFILE_RATE_HZ,
    compute_min_effective_inertia,
    stability_bounds,
)
from exoframe.safety.master_envelope import MasterEnvelope

DT = 1.0 / PROFILE_RATE_HZ
BASE = {"name": "g", "arm": {"upper_arm_mm": 330.0, "forearm_mm": 255.0}}


def _gains(kp=None, kd=None):
    g = {}
    if kp is not None:
        g["kp_nm_per_rad"] = kp
    if kd is not None:
        g["kd_nm_s_per_rad"] = kd
    return {**BASE, "gains": g}


def _spectral_radius(kp, kd, inertia, dt):
    """The sampled spring-damper's largest |eigenvalue| (semi-implicit Euler, torque held for the tick)."""
    a, b = kp * dt**2 / inertia, kd * dt / inertia
    m = np.array([[1.0 - a, dt * (1.0 - b)], [-a / dt, 1.0 - b]])
    return float(np.max(np.abs(np.linalg.eigvals(m))))


def test_the_inertia_table_is_what_the_model_gives():
    computed = compute_min_effective_inertia()
    for table, model in zip(MIN_EFFECTIVE_INERTIA_KG_M2, computed):
        assert table <= model < table * 1.01  # rounded down, 3 digits


@pytest.mark.parametrize("j", range(7))
def test_bounds_are_the_loops_stability_edge(j):
    inertia = MIN_EFFECTIVE_INERTIA_KG_M2[j]
    kd_max, _ = stability_bounds(DT)
    kd = 0.5 * kd_max[j]
    _, kp_max = stability_bounds(DT, np.full(7, kd))
    assert _spectral_radius(0.99 * kp_max[j], kd, inertia, DT) < 1.0
    assert _spectral_radius(1.01 * kp_max[j], kd, inertia, DT) > 1.0
    assert _spectral_radius(1e-6, 0.99 * kd_max[j], inertia, DT) < 1.0
    assert _spectral_radius(1e-6, 1.01 * kd_max[j], inertia, DT) > 1.0


def test_absurd_kp_is_refused_by_field_with_its_bound():
    with pytest.raises(ProfileError) as e:
        profile_from_dict(_gains(kp=[1e308] + [30.0] * 6), "p.toml")
    msg = str(e.value)
    assert "gains.kp_nm_per_rad[0] = 1e+308" in msg and "unless kp < (4 I - 2 kd dt)/dt^2 = 2" in msg, msg
    assert "field 'gains'" in msg


def test_kd_past_two_i_over_dt_is_refused():
    kd_max, _ = stability_bounds(DT)
    kd = [1.0, 1.0, 0.6, 0.6, 0.1, 0.1, 1.01 * kd_max[6]]
    kp = [30.0, 30.0, 20.0, 20.0, 4.0, 4.0, 1.0]
    with pytest.raises(ProfileError) as e:
        profile_from_dict(_gains(kp=kp, kd=kd), "p.toml")
    assert "gains.kd_nm_s_per_rad[6]" in str(e.value) and f"{kd_max[6]:.4g}" in str(e.value)
    kd[6] = 0.99 * kd_max[6]
    profile_from_dict(_gains(kp=kp, kd=kd), "p.toml")  # just inside (kp below its bound for that kd): accepted
    kp[6] = 4.0  # the same kd leaves kp < 0.04 I/dt^2 = 3.2 N m/rad: refused, with that bound
    with pytest.raises(ProfileError, match=r"gains.kp_nm_per_rad\[6\] = 4 N m/rad.*kp < .* = 3.2"):
        profile_from_dict(_gains(kp=kp, kd=kd), "p.toml")


def test_zero_safe_damping_is_refused():
    with pytest.raises(ProfileError) as e:
        profile_from_dict({**BASE, "safety": {"master": {"safe_damping_fraction": 0.0}}}, "p.toml")
    assert "safety.master.safe_damping_fraction" in str(e.value)


def test_the_demo_profile_is_inside():
    load_profile("profiles/demo.toml")


def test_envelope_damping_with_the_law_stays_stable():
    prof = load_profile("profiles/demo.toml")
    env = MasterEnvelope(prof, DT)
    inertia = np.asarray(MIN_EFFECTIVE_INERTIA_KG_M2)
    b = (env.kd_nm_s_per_rad + np.asarray(prof.gains.kd_nm_s_per_rad)) * DT / inertia
    assert np.all(b < 2.0)
    assert np.all(env.kd_safe_nm_s_per_rad * DT / inertia <= 1.0 + 1e-12)


#: smooth inputs: joint speed and acceleration inside the envelope's soft band (no shaping acts), N m per tick
V_SMOOTH = 0.75 * math.radians(120.0)
A_SMOOTH = 0.75 * 3.6


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(frac_kp=st.lists(st.floats(0.001, 0.999), min_size=7, max_size=7),
       frac_kd=st.lists(st.floats(0.001, 0.999), min_size=7, max_size=7),
       seed=st.integers(0, 2**31 - 1))
def test_law_and_envelope_never_jump_more_than_the_inputs_allow(frac_kp, frac_kd, seed):
    """Over the allowed gain range, smooth inputs (|dq| <= V_SMOOTH, |ddq| <= A_SMOOTH for both the reading and
    the desired motion) never make the torque jump by more than kp 2 V dt + kd 2 A dt per tick (the law's own
    Lipschitz bound; the envelope only clips there), and never past the torque bound."""
    kd_max, _ = stability_bounds(DT)
    kd = np.asarray(frac_kd) * kd_max
    _, kp_max = stability_bounds(DT, kd)
    kp = np.minimum(np.asarray(frac_kp) * kp_max, 1e6)
    prof = load_profile("profiles/demo.toml")
    env = MasterEnvelope(prof, DT)
    rng = np.random.default_rng(seed)
    q, dq = np.zeros(7), np.zeros(7)
    qd, dqd = rng.uniform(-0.05, 0.05, 7), np.zeros(7)
    g, ff = np.zeros(7), np.zeros(7)
    raw, out, prev = np.zeros(7), np.zeros(7), None
    acc, accd = rng.uniform(-A_SMOOTH, A_SMOOTH, 7), rng.uniform(-A_SMOOTH, A_SMOOTH, 7)
    bound = 2.0 * kp * V_SMOOTH * DT + 2.0 * kd * A_SMOOTH * DT + 1e-9
    for k in range(100):
        if k % 25 == 0:
            acc, accd = rng.uniform(-A_SMOOTH, A_SMOOTH, 7), rng.uniform(-A_SMOOTH, A_SMOOTH, 7)
        dq = np.clip(dq + acc * DT, -V_SMOOTH, V_SMOOTH)
        dqd = np.clip(dqd + accd * DT, -V_SMOOTH, V_SMOOTH)
        q, qd = q + dq * DT, qd + dqd * DT
        assert impedance_torque_into(g, kp, kd, qd, q, dqd, dq, ff, raw)
        env.apply(q, dq, raw, out)
        assert np.all(np.abs(out) <= env.tau_max_nm + 1e-12)
        if prev is not None:
            assert np.all(np.abs(out - prev) <= bound), (k, np.abs(out - prev), bound)
        prev = out.copy()
