"""The 1-DoF ablation (Table 3): output shape, physics checks against closed forms, and the trends."""

import argparse
import json

import numpy as np
import pytest

from exoframe.cli import experiment_cmd
from exoframe.experiments.ablation import AblationParams, run_ablation, simulate


@pytest.fixture(scope="module")
def full():
    return run_ablation()


def test_json_shape_is_exactly_the_issue(full):
    result, _ = full
    assert set(result) == {"C0", "C1", "C2", "C3", "params"}
    for label in ("C0", "C1", "C2", "C3"):
        assert set(result[label]) == {"peak_force_n", "rms_force_n", "free_rms_error_m"}
        assert all(np.isfinite(v) and v > 0 for v in result[label].values())
    json.dumps(result)  # serialisable
    assert result["params"]["lambda_f"] == 0.5 and "control" in result["params"]


def test_c1_is_c0_until_the_first_touch():
    p = AblationParams(duration_s=1.0)
    c0, c1 = simulate("C0", p), simulate("C1", p)
    first = int(np.argmax(c0["force_n"] > 0))
    assert first > 100
    assert np.array_equal(c0["master_m"][:first + 1], c1["master_m"][:first + 1])
    assert c1["force_n"][first + 50] < c0["force_n"][first + 50]  # then the reflected force acts


def test_c0_quasi_static_contact_force_matches_the_springs_in_series():
    """C0 (no feedback): near the deepest intended penetration the wall force is the slave servo and the
    wall in series pressing on s n_h - n_w."""
    p = AblationParams()
    s = simulate("C0", p)
    k = int(np.argmax(s["intended_m"]))
    k_series = p.slave_kp_n_per_m * p.wall_stiffness_n_per_m / (p.slave_kp_n_per_m + p.wall_stiffness_n_per_m)
    expected = k_series * (p.scale * s["master_m"][k] - p.wall_n_m)
    assert s["force_n"][k] == pytest.approx(expected, rel=0.05)


def test_c1_quasi_static_deflection_is_the_reflected_force_over_the_operator_stiffness():
    """C1: at the deepest intended point the operator's spring carries the reflected force,
    K_op (n_i - n_h) = lambda_f F (q_d = q_d0 = n_h: the master PD adds nothing)."""
    p = AblationParams()
    s = simulate("C1", p)
    k = int(np.argmax(s["intended_m"]))
    lhs = p.operator_stiffness_n_per_m * (s["intended_m"][k] - s["master_m"][k])
    assert lhs == pytest.approx(p.lambda_f * s["force_n"][k], rel=0.1)


def test_trends(full):
    """What the faithful model shows (see the report): C2 and C3 lower the peak well below C0, C2 costs
    free-space tracking, C3 keeps it closer to C0 than C2 does; C1 free space is C0's before contact."""
    r, _ = full
    assert r["C2"]["peak_force_n"] < 0.8 * r["C0"]["peak_force_n"]
    assert r["C3"]["peak_force_n"] < 0.8 * r["C0"]["peak_force_n"]
    assert r["C2"]["free_rms_error_m"] > r["C0"]["free_rms_error_m"]
    assert r["C3"]["free_rms_error_m"] < r["C2"]["free_rms_error_m"]
    assert r["C2"]["rms_force_n"] < r["C1"]["rms_force_n"] < r["C0"]["rms_force_n"]


def test_cli_json_and_plot(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    experiment_cmd.add_experiments(sub, ["ablation"])
    args = parser.parse_args(["ablation", "--json", "--out", str(tmp_path), "--duration", "1.2"])
    assert args.func(args) == 0
    printed = json.loads(capsys.readouterr().out)
    assert set(printed) == {"C0", "C1", "C2", "C3", "params"}
    assert json.loads((tmp_path / "ablation.json").read_text()) == printed
    assert (tmp_path / "ablation.png").stat().st_size > 10000
    args = parser.parse_args(["ablation", "--out", str(tmp_path / "t"), "--duration", "1.2"])
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert "C3+hyst" in text and "peak F (N)" in text
