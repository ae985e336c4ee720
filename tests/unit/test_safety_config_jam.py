"""The [safety] table's validation and the jam detector."""

import math

import numpy as np
import pytest

from exoframe.profile import ProfileError, load_profile, new_profile, profile_from_dict, update_profile
from exoframe.safety.config import SafetyConfig
from exoframe.safety.jam import MISMATCH, OK, STALL, STILL_MISMATCH_TIME_S, TORQUE_NOISE_FRACTION, JamDetector

ARM = {"upper_arm_mm": 330.0, "forearm_mm": 255.0}


def test_defaults_are_the_papers_limits():
    c = SafetyConfig()
    assert c.master.speed_max_deg_s == 120.0 and c.master.accel_max_rad_s2 == 3.6
    assert c.slave.ee_speed_max_m_s == 0.2 and c.slave.qp_backend == "daqp"
    assert new_profile("x").safety == c  # no [safety] table: the documented defaults


@pytest.mark.parametrize("table, field", [
    ({"master": {"speed_max_deg_s": 150.0}}, "master.speed_max_deg_s"),   # may lower, never raise
    ({"slave": {"ee_speed_max_m_s": 0.3}}, "slave.ee_speed_max_m_s"),
    ({"master": {"accel_max_rad_s2": 4.0}}, "master.accel_max_rad_s2"),
    ({"slave": {"qp_backend": "gurobi-not-here"}}, "slave.qp_backend"),
    ({"slave": {"workspace_min_m": [0, 0, 0]}}, "slave"),
    ({"slave": {"workspace_min_m": [0, 0, 1], "workspace_max_m": [1, 1, 0.5]}}, "slave"),
    ({"watchdog": {"master_sample_timout_s": 0.01}}, "watchdog.master_sample_timout_s"),  # typo
    ({"jam": {"stall_time_s": -1}}, "jam.stall_time_s"),
])
def test_bad_tables_name_the_field(table, field):
    # validated once, when the profile is read: the error names the source and the field under [safety]
    with pytest.raises(ProfileError) as e:
        profile_from_dict({"name": "x", "arm": ARM, "safety": table}, "bad.toml")
    assert f"bad.toml: field 'safety.{field}'" in str(e.value)


def test_bad_table_in_a_file_names_file_and_field(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("name = 'x'\n[arm]\nupper_arm_mm = 330.0\nforearm_mm = 255.0\n"
                    "[safety.master]\nspeed_max_deg_s = 150.0\n")
    with pytest.raises(ProfileError) as e:
        load_profile(path)
    assert f"{path}: field 'safety.master.speed_max_deg_s': " in str(e.value) and "120" in str(e.value)


def test_profile_table_is_read_and_frozen():
    p = update_profile(new_profile("x"), safety={"master": {"speed_max_deg_s": 90.0},
                                                 "slave": {"qp_backend": "osqp"}})
    c = p.safety
    assert isinstance(c, SafetyConfig)
    assert c.master.speed_max_deg_s == 90.0 and c.slave.qp_backend == "osqp"
    assert c.sensor == SafetyConfig().sensor  # tables not given keep their defaults
    with pytest.raises(Exception):
        c.master.speed_max_deg_s = 200.0  # frozen
    from exoframe.safety.master_envelope import MasterEnvelope

    assert MasterEnvelope(p, 0.001).dq_max_rad_s[0] == pytest.approx(math.radians(90.0))


def jam():
    return JamDetector(np.full(3, 10.0), SafetyConfig().jam)


def test_stall_needs_high_torque_no_motion_and_large_error_for_the_stall_time():
    d = jam()
    q, dq, qd = np.zeros(3), np.zeros(3), np.array([0.0, math.radians(8), 0.0])
    tau = np.array([0.0, 6.0, 0.0])  # 60 % of the bound on joint 1
    t = 0.0
    while t < 0.29:
        assert d.update(t, q, dq, qd, tau) == OK
        t += 0.01
    assert d.update(0.31, q, dq, qd, tau) == STALL and d.joint == 1
    # low torque, or moving, or small error: never
    for tau2, dq2, qd2 in ((np.array([0, 4.0, 0]), dq, qd), (tau, np.array([0, 0.1, 0]), qd),
                           (tau, dq, np.array([0, math.radians(3), 0]))):
        d = jam()
        assert all(d.update(k * 0.01, q, dq2, qd2, tau2) == OK for k in range(100))


def test_torque_mismatch_after_its_time_and_nan_never_counts():
    d = jam()
    z = np.zeros(3)
    moving = np.full(3, math.radians(10.0))  # 10 deg/s: above the still speed, the wearer may be pushing the link
    meas, model = np.array([0.0, 0.0, 4.0]), np.zeros(3)  # 4 N m off: 40 % of the bound (threshold 30 %)
    assert d.update(0.0, z, moving, z, z, meas, model) == OK
    assert d.update(0.05, z, moving, z, z, meas, model) == OK
    assert d.update(0.11, z, moving, z, z, meas, model) == MISMATCH and d.joint == 2
    d = jam()
    nan = np.full(3, np.nan)
    assert all(d.update(k * 0.05, z, z, z, z, nan, model) == OK for k in range(10))


def test_torque_into_a_still_joint_is_a_jam_after_the_short_timer():
    d = jam()
    z = np.zeros(3)
    meas, model = np.array([0.0, 4.0, 0.0]), np.zeros(3)  # 40 % of the bound, joint 1 not moving
    dt = 0.002
    k = 0
    while k * dt < STILL_MISMATCH_TIME_S - 1e-9:
        assert d.update(k * dt, z, z, z, z, meas, model) == OK
        k += 1
    assert d.update(k * dt, z, z, z, z, meas, model) == MISMATCH and d.joint == 1
    # one tick of motion restarts the still timer (the long timer keeps running)
    d = jam()
    assert d.update(0.0, z, z, z, z, meas, model) == OK
    assert d.update(0.006, z, np.full(3, 0.1), z, z, meas, model) == OK
    assert d.update(0.012, z, z, z, z, meas, model) == OK
    assert d.update(0.021, z, z, z, z, meas, model) == OK  # 9 ms since it was still again
    assert d.update(0.023, z, z, z, z, meas, model) == MISMATCH
    # a residual below the threshold on a still joint never counts, however long
    d = jam()
    small = np.array([0.0, 2.9, 0.0])
    assert all(d.update(k * dt, z, z, z, z, small, model) == OK for k in range(500))


def test_still_joint_threshold_is_far_above_the_stated_torque_noise():
    """Noise at TORQUE_NOISE_FRACTION of the bound on every joint for 10^5 ticks of a still arm: no jam."""
    tau_max = np.full(3, 10.0)
    d = JamDetector(tau_max, SafetyConfig().jam)
    rng = np.random.default_rng(5)
    z = np.zeros(3)
    noise = rng.normal(0.0, TORQUE_NOISE_FRACTION * 10.0, (100_000, 3))
    assert SafetyConfig().jam.mismatch_fraction / TORQUE_NOISE_FRACTION >= 15.0
    assert all(d.update(k * 0.002, z, z, z, z, noise[k], z) == OK for k in range(len(noise)))


def test_the_default_qp_backend_is_checked_without_importing_qpsolvers():
    """daqp, which the motion filter calls directly, is checked by importing it (qpsolvers' import tries every
    solver it knows: 0.3-0.5 s of every run's start); another name still goes through qpsolvers' list."""
    import subprocess
    import sys

    code = ("import sys; from exoframe.safety.config import check_qp_backend, SafetyConfig; "
            "check_qp_backend('daqp'); SafetyConfig(); from exoframe.profile import new_profile; new_profile('x'); "
            "print('qpsolvers' in sys.modules)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and p.stdout.strip() == "False", p.stderr
    from exoframe.safety.config import check_qp_backend

    check_qp_backend("osqp")  # installed: no error
    with pytest.raises(ValueError, match=r"QP backend 'gurobi-not-here' is not installed; installed: .*daqp"):
        check_qp_backend("gurobi-not-here")
