"""Issue 16, items 1 and 3: every float of a profile is finite, and a profile cannot switch a detector off.

Each case is refused when the profile is read (``profile validate`` and ``run`` both load through
:func:`exoframe.profile.profile_from_dict`), with an error naming the field.
"""

import math

import pytest

from exoframe.profile import DEFAULT_PHYSIOLOGICAL_MAX_NM, ProfileError, profile_from_dict
from exoframe.safety.config import SafetyConfig

ARM = {"upper_arm_mm": 339.0, "forearm_mm": 256.0}
NAN, INF = float("nan"), float("inf")


def _load(**tables):
    return profile_from_dict({"name": "x", "arm": ARM, **tables}, "bad.toml")


def _refused(field: str, **tables) -> str:
    with pytest.raises(ProfileError) as e:
        _load(**tables)
    msg = str(e.value)
    assert f"bad.toml: field '{field}'" in msg, msg
    return msg


# item 1: every float is finite ------------------------------------------------------------------------
@pytest.mark.parametrize("tables, field", [
    ({"teleop": {"master_to_slave_rpy_rad": [NAN, 0.0, 0.0]}}, "teleop.master_to_slave_rpy_rad.0"),  # the issue's
    ({"teleop": {"master_to_slave_rpy_rad": [0.0, INF, 0.0]}}, "teleop.master_to_slave_rpy_rad.1"),
    ({"teleop": {"scale": NAN}}, "teleop.scale"),
    ({"teleop": {"lambda_f": NAN}}, "teleop.lambda_f"),
    ({"arm": {**ARM, "upper_calibration": {"slope_mm_per_v": NAN, "intercept_mm": 0.0, "r2": 1.0, "ssr_mm2": 0.0,
                                           "max_residual_mm": 0.0, "n": 2, "date": "2026-01-01"}}},
     "arm.upper_calibration.slope_mm_per_v"),
    ({"limits": {"physiological_max_nm": [NAN, 55, 35, 50, 8, 9, 8]}}, "limits.physiological_max_nm.0"),
    ({"gains": {"kd_nm_s_per_rad": [1, 1, 0.6, 0.6, 0.1, 0.1, NAN]}}, "gains.kd_nm_s_per_rad.6"),
    ({"safety": {"slave": {"workspace_min_m": [NAN, 0, 0], "workspace_max_m": [1, 1, 1]}}},
     "safety.slave.workspace_min_m.0"),
    ({"safety": {"watchdog": {"device_timeout_s": NAN}}}, "safety.watchdog.device_timeout_s"),
    ({"control": {"f_safe_n": INF}}, "control.f_safe_n"),
    ({"control": {"hysteresis_n": NAN}}, "control.hysteresis_n"),
    ({"control": {"pinv_lambda_max": INF}}, "control.pinv_lambda_max"),
    # the free-form tables (a plugin's config, the scene, the calibration history) as well
    ({"plugins": {"mapping": {"name": "scaled-pose", "config": {"scale": NAN}}}}, "plugins.mapping.config"),
    ({"scene": {"obstacles": [{"pos_m": [0.5, NAN, 0.2]}]}}, "scene"),
    ({"arm": {**ARM, "calibration_history": [{"slope_mm_per_v": INF}]}}, "arm.calibration_history"),
])
def test_a_non_finite_float_anywhere_in_a_profile_is_refused(tables, field):
    msg = _refused(field, **tables)
    assert "finite" in msg


# item 3: a profile cannot switch detectors off -------------------------------------------------------
@pytest.mark.parametrize("table, field, allowed", [
    # the issue's cases
    ({"sensor": {"dq_impossible_deg_s": INF}}, "sensor.dq_impossible_deg_s", "finite"),
    ({"sensor": {"dq_impossible_deg_s": 5000.0}}, "sensor.dq_impossible_deg_s", "1000"),
    ({"sensor": {"arm_jump_max_mm": INF}}, "sensor.arm_jump_max_mm", "finite"),
    ({"sensor": {"arm_jump_max_mm": 50.0}}, "sensor.arm_jump_max_mm", "5"),
    ({"jam": {"tracking_error_deg": 1e9}}, "jam.tracking_error_deg", "5"),
    ({"jam": {"still_speed_deg_s": 1e9}}, "jam.still_speed_deg_s", "2"),
    ({"sensor": {"q_min_deg": [-1e9] * 7, "q_max_deg": [1e9] * 7}}, "sensor.q_min_deg", "-45"),
    ({"sensor": {"q_max_deg": [1e9] * 7}}, "sensor.q_max_deg", "170"),
    ({"sensor": {"q_min_deg": [-10.0] * 3}}, "sensor.q_min_deg", "7"),
    ({"sensor": {"q_max_deg": [10.0] * 8}}, "sensor.q_max_deg", "7"),
    ({"sensor": {"q_min_deg": [NAN] + [0.0] * 6}}, "sensor.q_min_deg.0", "finite"),
    # the other detector thresholds: lowered yes, raised past the documented value no
    ({"sensor": {"joint_margin_deg": 20.0}}, "sensor.joint_margin_deg", "10"),
    ({"jam": {"torque_fraction": 0.9}}, "jam.torque_fraction", "0.5"),
    ({"jam": {"stall_time_s": 2.0}}, "jam.stall_time_s", "0.3"),
    ({"jam": {"mismatch_fraction": 1.0}}, "jam.mismatch_fraction", "0.3"),
    ({"jam": {"mismatch_time_s": 1.0}}, "jam.mismatch_time_s", "0.1"),
    ({"master": {"accel_max_rad_s2": INF}}, "master.accel_max_rad_s2", "finite"),
])
def test_a_profile_cannot_loosen_a_detector(table, field, allowed):
    msg = _refused(f"safety.{field}", safety=table)
    assert allowed in msg, msg


def test_detector_limits_can_be_lowered():
    p = _load(safety={"sensor": {"dq_impossible_deg_s": 500.0, "arm_jump_max_mm": 2.0, "joint_margin_deg": 5.0,
                                 "q_min_deg": [-40.0, -20.0, -60.0, 5.0, -70.0, -60.0, -30.0],
                                 "q_max_deg": [160.0, 140.0, 80.0, 140.0, 70.0, 70.0, 15.0]},
                      "jam": {"tracking_error_deg": 3.0, "still_speed_deg_s": 1.0, "torque_fraction": 0.4,
                              "stall_time_s": 0.2, "mismatch_fraction": 0.2, "mismatch_time_s": 0.05}})
    assert p.safety.sensor.q_max_deg[0] == 160.0 and p.safety.jam.stall_time_s == 0.2
    # the documented defaults themselves are valid, and the q range override is the exo model's at most
    assert SafetyConfig().sensor.dq_impossible_deg_s == 1000.0
    exo = _load(safety={"sensor": {"q_min_deg": [-45.0, -30.0, -70.0, 0.0, -80.0, -70.0, -35.0],
                                   "q_max_deg": [170.0, 150.0, 90.0, 145.0, 80.0, 80.0, 20.0]}})
    assert exo.safety.sensor.q_min_deg[3] == 0.0


def test_q_range_override_needs_min_below_max():
    _refused("safety.sensor", safety={"sensor": {"q_min_deg": [10.0] * 7, "q_max_deg": [5.0] * 7}})


@pytest.mark.parametrize("gains, field", [
    ({"kp_nm_per_rad": [INF, 30, 20, 20, 4, 4, 4]}, "gains.kp_nm_per_rad.0"),   # the issue's kp = inf
    ({"kp_nm_per_rad": [NAN, 30, 20, 20, 4, 4, 4]}, "gains.kp_nm_per_rad.0"),
    ({"kd_nm_s_per_rad": [1, 1, 0.6, 0.6, 0.1, 0.1, -INF]}, "gains.kd_nm_s_per_rad.6"),
])
def test_gains_are_finite(gains, field):
    assert "finite" in _refused(field, gains=gains)


def test_physiological_maximum_above_the_documented_ceiling_is_refused():
    from exoframe.profile import PHYSIOLOGICAL_CEILING_NM

    # the issue's case: 999 N m validated although docs/safety.md says it is refused
    msg = _refused("limits.physiological_max_nm", limits={"physiological_max_nm": [999, 55, 35, 50, 8, 9, 8]})
    assert "joint 0" in msg and f"{PHYSIOLOGICAL_CEILING_NM[0]:g}" in msg
    for j, ceiling in enumerate(PHYSIOLOGICAL_CEILING_NM):
        over = list(DEFAULT_PHYSIOLOGICAL_MAX_NM)
        over[j] = ceiling * 1.01
        assert f"joint {j}" in _refused("limits.physiological_max_nm", limits={"physiological_max_nm": over})
    # the ceiling itself and the defaults are allowed
    assert _load(limits={"physiological_max_nm": list(PHYSIOLOGICAL_CEILING_NM)}).limits.physiological_max_nm[0] \
        == PHYSIOLOGICAL_CEILING_NM[0]
    assert all(d <= c for d, c in zip(DEFAULT_PHYSIOLOGICAL_MAX_NM, PHYSIOLOGICAL_CEILING_NM))
    assert all(math.isfinite(c) for c in PHYSIOLOGICAL_CEILING_NM)


def test_the_shipped_profiles_still_validate():
    from pathlib import Path

    from exoframe.profile import load_profile

    for path in sorted((Path(__file__).resolve().parents[2] / "profiles").glob("*.toml")):
        load_profile(path)


def test_the_issues_nan_rotation_in_a_toml_file_fails_validation(tmp_path):
    # TOML has nan and inf literals: `teleop.master_to_slave_rpy_rad = [nan, 0, 0]` passed `profile validate`
    from exoframe.profile import load_profile

    path = tmp_path / "nan.toml"
    path.write_text('name = "nan"\n[arm]\nupper_arm_mm = 339.0\nforearm_mm = 256.0\n'
                    "[teleop]\nmaster_to_slave_rpy_rad = [nan, 0.0, 0.0]\n"
                    "[safety.sensor]\ndq_impossible_deg_s = inf\n")
    with pytest.raises(ProfileError) as e:
        load_profile(path)
    msg = str(e.value)
    assert f"{path}: field 'teleop.master_to_slave_rpy_rad.0'" in msg and "finite" in msg
    assert f"{path}: field 'safety.sensor.dq_impossible_deg_s'" in msg
