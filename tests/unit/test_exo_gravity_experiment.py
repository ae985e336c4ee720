"""``exoframe experiment gravity`` (Fig. 9): peaks and margins, checked against eq. (2)-(3) independently."""

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from exoframe.cli import experiment_cmd
from exoframe.exo.geometry import JOINT_NAMES, MOTOR_RATED_NM
from exoframe.exo.potential import gravity_from_potential_nm
from exoframe.experiments import gravity as exp
from exoframe.profile import load_profile

DEMO = Path(__file__).resolve().parents[2] / "profiles" / "demo.toml"


def test_peaks_and_margins_match_the_potential_gradient():
    prof = load_profile(DEMO)
    result, series = exp.run_gravity_experiment(prof, exp.GravityParams(duration_s=2.0, rate_hz=25.0))
    assert result["ik_converged_fraction"] == 1.0 and result["max_tracking_error_m"] < 1e-4
    g_ref = np.array([gravity_from_potential_nm(q, 0.339, 0.256) for q in series["q_rad"]])
    np.testing.assert_allclose(series["gravity_nm"], g_ref, atol=2e-6)
    physio = np.asarray(prof.limits.physiological_max_nm) * 0.8
    for k, name in enumerate(JOINT_NAMES):
        j = result["joints"][name]
        assert j["peak_abs_gravity_nm"] == pytest.approx(np.abs(g_ref[:, k]).max(), abs=2e-6)
        assert j["margin_to_rated_nm"] == pytest.approx(MOTOR_RATED_NM[k] - j["peak_abs_gravity_nm"])
        assert j["margin_to_physiological_80pct_nm"] == pytest.approx(physio[k] - j["peak_abs_gravity_nm"])
    # the hand moves, so the shoulder load does too; the arm's weight is well inside the RS03's rating
    assert np.ptp(series["gravity_nm"][:, 1]) > 0.5
    assert result["within_rated"]


def test_cli_writes_json_and_plot(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    experiment_cmd.add_experiments(parser.add_subparsers(), ["gravity"])
    args = parser.parse_args(["gravity", "--profile", str(DEMO), "--out", str(tmp_path), "--duration", "1",
                              "--rate", "20"])
    assert args.func(args) == 0
    rec = json.loads((tmp_path / "gravity.json").read_text())
    assert list(rec["joints"]) == list(JOINT_NAMES)
    assert (tmp_path / "gravity.png").stat().st_size > 10_000
    assert "shoulder_flexion" in capsys.readouterr().out
