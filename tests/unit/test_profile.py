import hashlib

import pytest

from exoframe.cli.main import main
from exoframe.profile import (
    Profile,
    ProfileError,
    load_profile,
    new_profile,
    profile_to_toml,
    resolve_profile_path,
    save_profile,
    update_profile,
)

GOOD = """name = "ana"
[arm]
upper_arm_mm = 320.0
forearm_mm = 250.0
"""


def _digest(p):
    return hashlib.sha256(p.read_bytes()).hexdigest()


def test_round_trip(tmp_path):
    p = new_profile("ana", 320, 250)
    p = update_profile(p, teleop={"scale": 1.5, "lambda_f": 0.3, "master_to_slave_rpy_rad": [0, 0, 0.5]})
    path = save_profile(p, tmp_path / "ana.toml")
    q = load_profile(path)
    assert q == p
    assert q.teleop.scale == 1.5 and q.arm.upper_arm_mm == 320


def test_round_trip_keeps_the_typed_safety_and_control_tables(tmp_path):
    p = update_profile(new_profile("ana", 320, 250),
                       safety={"master": {"speed_max_deg_s": 90.0},
                               "slave": {"workspace_min_m": [0.2, -0.4, 0.05], "workspace_max_m": [0.8, 0.4, 0.8]}},
                       control={"k_a_n_per_m": [400, 500, 600], "f_safe_n": 3.0})
    text = profile_to_toml(p)
    # saved: what differs from the documented defaults, nothing else
    assert "[safety.master]\nspeed_max_deg_s = 90.0\n\n" in text and "f_safe_n = 3.0" in text
    assert "safety.jam" not in text and "alpha_low" not in text and "qp_backend" not in text
    q = load_profile(save_profile(p, tmp_path / "ana.toml"))
    assert q == p
    assert q.safety.master.speed_max_deg_s == 90.0 and q.safety.slave.workspace_max_m == [0.8, 0.4, 0.8]
    assert q.safety.jam == p.safety.jam and q.safety.sensor.q_min_deg is None  # None is dropped, read back
    assert q.control.array("k_a_n_per_m")[1, 1] == 500.0 and q.control.f_safe_n == 3.0


def test_load_by_name_from_env_dir(tmp_path, monkeypatch):
    (tmp_path / "ana.toml").write_text(GOOD)
    monkeypatch.setenv("EXOFRAME_PROFILES_DIR", str(tmp_path))
    assert load_profile("ana").name == "ana"
    assert resolve_profile_path("ana") == tmp_path / "ana.toml"
    with pytest.raises(ProfileError, match="profiles in .*: ana"):
        load_profile("bob")


def test_atomic_save_never_leaves_a_torn_file(tmp_path, monkeypatch):
    path = tmp_path / "ana.toml"
    path.write_text(GOOD)
    before = _digest(path)
    import exoframe.profile as prof_mod

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(prof_mod.os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        save_profile(new_profile("ana", 330, 260), path)
    assert _digest(path) == before
    assert [p.name for p in tmp_path.iterdir()] == ["ana.toml"]  # temp file cleaned up


BAD = [
    ("name = 'x'\n", "arm", "Field required"),
    (GOOD.replace("320.0", "120.0"), "arm.upper_arm_mm", "280-380"),
    (GOOD.replace("250.0", "400.0"), "arm.forearm_mm", "220-300"),
    (GOOD + "[teleop]\nscale = -1\n", "teleop.scale", "greater than 0"),
    (GOOD + "[teleop]\nlambda_f = 'big'\n", "teleop.lambda_f", "valid number"),
    (GOOD + "[gains]\nkp_nm_per_rad = [1, 2, 3]\n", "gains.kp_nm_per_rad", "at least 7"),
    (GOOD + "[gains]\nkd_nm_s_per_rad = [1, 1, 1, 0, 1, 1, 1]\n", "gains.kd_nm_s_per_rad", "positive definite"),
    (GOOD + "[limits]\nphysiological_max_nm = [60, 55, 35, 50, 8, 9, -8]\n", "limits.physiological_max_nm",
     "allowed: a physiological maximum > 0"),
    (GOOD + "[arm.extra]\nfoo = 1\n", "arm.extra", "unknown field"),
    ("colour = 'red'\n" + GOOD, "colour", "unknown field"),
    (GOOD.replace('"ana"', '"a/b"'), "name", "pattern"),
    ("name = 'x'\n[arm\n", "", "not valid TOML"),
    # the subsystem tables are validated at load too, under their own names
    (GOOD + "[safety.master]\nspeed_max_deg_s = 150.0\n", "safety.master.speed_max_deg_s",
     "less than or equal to 120"),
    (GOOD + "[safety.watchdog]\nmaster_sample_timout_s = 0.01\n", "safety.watchdog.master_sample_timout_s",
     "unknown field"),
    (GOOD + "[control]\nm_a_kg = -1.0\n", "control.m_a_kg", "positive definite"),
]


@pytest.mark.parametrize("text, field, allowed", BAD)
def test_invalid_profiles_name_file_field_and_rule_and_are_untouched(tmp_path, text, field, allowed, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    before = _digest(path)
    with pytest.raises(ProfileError) as ei:
        load_profile(path)
    msg = str(ei.value)
    assert str(path) in msg and allowed in msg
    if field:
        assert f"field '{field}'" in msg
    assert main(["profile", "validate", str(path)]) == 1
    assert allowed in capsys.readouterr().err
    assert _digest(path) == before


def test_validate_checks_plugin_names_and_configs(tmp_path, capsys):
    path = tmp_path / "p.toml"
    path.write_text(GOOD + "[plugins.feedback]\nname = 'forse-blend'\n")
    assert main(["profile", "validate", str(path)]) == 1
    err = capsys.readouterr().err
    assert "forse-blend" in err and "installed feedback: " in err and "none" in err


def test_validate_refuses_a_normal_removal_the_slave_cannot_feed(tmp_path, capsys):
    """``contact_rate_removal = 'normal'`` on a slave that reports no contact normal (the template slave) and no
    stated ``surface_normal``: ``profile validate`` says so, as the run would at start-up; a stated normal or the
    default "auto" passes."""
    pytest.importorskip("example_slave")
    path = tmp_path / "p.toml"
    base = GOOD + "[plugins.slave]\nname = 'example-slave'\n[safety.slave]\n"
    path.write_text(base + "contact_rate_removal = 'normal'\n")
    assert main(["profile", "validate", str(path)]) == 1
    err = capsys.readouterr().err
    assert "contact_rate_removal = 'normal' needs the contact normal" in err and "'example-slave'" in err
    for ok in ("contact_rate_removal = 'normal'\nsurface_normal = [0, 0, 1]\n", "contact_rate_removal = 'auto'\n"):
        path.write_text(base + ok)
        assert main(["profile", "validate", str(path)]) == 0, capsys.readouterr().err


def test_shipped_profiles_validate(capsys):
    from pathlib import Path

    root = Path(__file__).resolve().parents[2] / "profiles"
    files = sorted(str(p) for p in root.glob("*.toml"))
    assert files
    assert main(["profile", "validate", *files]) == 0, capsys.readouterr().err


def test_cli_new_show_list(tmp_path, capsys):
    d = str(tmp_path)
    assert main(["profile", "--profiles-dir", d, "new", "cara", "--upper-arm-mm", "300"]) == 0
    assert (tmp_path / "cara.toml").is_file()
    assert main(["profile", "--profiles-dir", d, "new", "cara"]) == 2  # no silent overwrite
    assert main(["profile", "--profiles-dir", d, "show", "cara"]) == 0
    assert "upper_arm_mm = 300.0" in capsys.readouterr().out
    (tmp_path / "broken.toml").write_text("name = 'b'\n")
    assert main(["profile", "--profiles-dir", d, "list"]) == 0
    out = capsys.readouterr().out
    assert "cara" in out and "broken" in out and "INVALID" in out


def test_profile_is_frozen():
    p = new_profile("x")
    with pytest.raises(Exception):
        p.name = "y"
    assert isinstance(p, Profile)
    assert "name = \"x\"" in profile_to_toml(p)
