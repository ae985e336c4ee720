"""ControlConfig: the profile's [control] table."""

import numpy as np
import pytest

from exoframe.control.config import ControlConfig
from exoframe.profile import ProfileError, new_profile, profile_from_dict, resolve_control_config, update_profile

ARM = {"upper_arm_mm": 330.0, "forearm_mm": 255.0}


def _control(table: dict, source: str = "bad.toml") -> ControlConfig:
    """The [control] table as a profile reads it (validated once, at load)."""
    return profile_from_dict({"name": "ctl", "arm": ARM, "control": table}, source).control


def test_matrix_forms_scalar_diagonal_full():
    c = _control({"m_a_kg": 2.0, "k_a_n_per_m": [100, 200, 300],
                  "c_a_n_s_per_m": [[50, 1, 0], [1, 50, 0], [0, 0, 50]]})
    assert np.array_equal(c.array("m_a_kg"), 2 * np.eye(3))
    assert np.array_equal(c.array("k_a_n_per_m"), np.diag([100.0, 200.0, 300.0]))
    assert c.array("c_a_n_s_per_m")[0, 1] == 1.0
    assert ControlConfig().alpha_low == 0.85 and ControlConfig().alpha_high == 0.25
    assert ControlConfig().hysteresis_n == 0.0  # off by default: exactly eq. (14)
    assert new_profile("x").control == ControlConfig()  # no [control] table: the documented defaults


@pytest.mark.parametrize("table, message", [
    ({"k_a_n_per_m": [100, -1, 100]}, "k_a_n_per_m must be positive definite"),
    ({"m_a_kg": 0.0}, "m_a_kg must be positive definite"),
    ({"c_a_n_s_per_m": [[1, 2, 0], [0, 1, 0], [0, 0, 1]]}, "must be symmetric"),
    ({"c_a_n_s_per_m": [[10, 20, 0], [20, 10, 0], [0, 0, 10]]}, "positive definite"),
    ({"k_f_n_per_m": [1, 2]}, "shape"),
    ({"k_f_n_per_m": -1.0}, "positive semi-definite"),
    ({"alpha_low": 0.2, "alpha_high": 0.5}, "alpha_high"),
    ({"alpha_low": 1.5}, "less than or equal to 1"),
    ({"hysteresis_n": 3.0, "f_safe_n": 2.0}, "hysteresis_n"),
    ({"f_safe_n": 0}, "greater than 0"),
    ({"discretisation": "euler"}, "zoh"),
    ({"k_a": 1.0}, "unknown field"),
])
def test_bad_tables_name_the_field(table, message):
    with pytest.raises(ProfileError, match=message) as e:
        _control(table)
    assert "bad.toml: field 'control" in str(e.value)


def test_frozen():
    with pytest.raises(Exception):
        ControlConfig().f_safe_n = 3.0


def test_from_profile_and_overrides():
    prof = update_profile(new_profile("ctl"), control={"f_safe_n": 5.0, "k_a_n_per_m": 800})
    c = prof.control
    assert c.f_safe_n == 5.0 and c.array("k_a_n_per_m")[2, 2] == 800
    r = resolve_control_config(prof, {"hysteresis_n": 1.0})
    assert r.f_safe_n == 5.0 and r.hysteresis_n == 1.0
    assert resolve_control_config(prof) is prof.control  # no overrides: the profile's own, not a copy
    with pytest.raises(ProfileError, match=r"<profile ctl2>: field 'control.m_a_kg'"):
        update_profile(new_profile("ctl2"), control={"m_a_kg": -1})
    with pytest.raises(ProfileError, match=r"strategy x: field 'f_safe_n'"):
        resolve_control_config(prof, {"f_safe_n": -1.0}, "strategy x")
    assert resolve_control_config(None) == ControlConfig()
