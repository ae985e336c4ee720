"""``exoframe calibrate dynamics --device aimech-sim``: the AIMech driver against its motor simulator, an
as-built device of a seed the test did not tune on; the issue's thresholds on its own JSON.

One run (~40 s of CPU on an idle 2-core machine, ~120 s of session time) serves every assertion."""

from __future__ import annotations

import json

import pytest

from exoframe.cli.main import main

SEED = 7


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from exoframe.profile import new_profile, save_profile, update_profile

    d = tmp_path_factory.mktemp("devcal")
    prof = update_profile(new_profile("op", 339.0, 256.0), device={"seed": 2})
    save_profile(prof, d / "op.toml")
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["calibrate", "dynamics", "--device", "aimech-sim", "--device-seed", str(SEED), "--profile",
                     str(d / "op.toml"), "--out", str(d / "out"), "--json"])
    assert code == 0
    return d, json.loads(buf.getvalue())


def test_identified_gravity_leaves_a_tenth_of_the_nominal_residual_on_20_heldout_poses(run):
    _, s = run
    h = s["heldout_rms_residual_nm"]
    assert len(json.loads((run[0] / "out" / "device-calibration.json").read_text())["heldout_poses_rad"]) == 20
    assert h["nominal"] > 0.05  # the as-built device is not its model
    assert h["identified"] <= 0.10 * h["nominal"], h


def test_identified_friction_is_within_15_percent_of_the_device(run):
    _, s = run
    assert s["friction_rel_error_max"] <= 0.15, s["friction_rel_error"]


def test_hands_off_drift_with_the_identified_model_is_a_fifth_of_the_nominal(run):
    _, s = run
    d = s["drift_m"]
    assert d["nominal"] > 0.005  # m: the nominal compensation lets the arm sag
    assert d["identified"] <= 0.2 * d["nominal"], d


def test_run_fits_in_two_minutes_of_session_time_and_writes_its_report(run):
    d, s = run
    assert s["session_s"] <= 120.0
    assert 1.0 <= s["condition_number"] <= 100.0
    out = d / "out"
    for f in ("report.md", "heldout_residuals.png", "hands_off_drift.png", "summary.json"):
        assert (out / f).stat().st_size > 0
    assert "Held-out poses" in (out / "report.md").read_text()


def test_the_profile_references_the_calibration_and_the_master_uses_it(run, capsys):
    from exoframe.identification.calfile import CalibrationFileError, station_exo_model
    from exoframe.profile import load_profile, save_profile, update_profile

    d, s = run
    prof = load_profile(d / "op.toml")
    assert prof.device.seed == SEED and prof.device.calibration == s["calibration_file"]
    assert main(["profile", "show", str(d / "op.toml")]) == 0
    assert "# dynamics model: identified from" in capsys.readouterr().out
    station_exo_model(prof)  # loads: the file is this device's
    other = update_profile(prof, device={**prof.device.model_dump(mode="json"), "seed": SEED + 1})
    with pytest.raises(CalibrationFileError, match=f"aimech-sim/seed-{SEED}"):
        station_exo_model(other)
    save_profile(other, d / "other.toml")
