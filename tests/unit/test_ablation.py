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


def test_table3_directions_with_the_default_operator(full):
    """Table 3's directions with the default operator (K_op 400 N/m, damping ratio 0.7), each by a margin far
    above the model's numerics (the 1-DoF model is deterministic; the old under-damped operator, zeta 0.35,
    gave C1 +30 % free-space error and fails the first assertion):
    C1 = C0 in free space (within 5 %; measured +1 %) with a lower peak (< 0.8 C0; measured -29 %);
    C2 a lower peak (< 0.8 C0; -34 %) at worse free-space tracking (> 1.3 C0; +58 %);
    C3 a lower peak (< 0.8 C0; -30 %) with free-space tracking close to C0 (< 1.1 C0; +5 %), far better than C2
    (< 0.8 C2). Not asserted: C3's peak is 5 % above C2's (the impact spike; see docs/control.md)."""
    r, _ = full
    c0, c1, c2, c3 = (r[k] for k in ("C0", "C1", "C2", "C3"))
    assert abs(c1["free_rms_error_m"] / c0["free_rms_error_m"] - 1.0) < 0.05
    assert c1["peak_force_n"] < 0.8 * c0["peak_force_n"]
    assert c2["peak_force_n"] < 0.8 * c0["peak_force_n"]
    assert c2["free_rms_error_m"] > 1.3 * c0["free_rms_error_m"]
    assert c3["peak_force_n"] < 0.8 * c0["peak_force_n"]
    assert c3["free_rms_error_m"] < 1.1 * c0["free_rms_error_m"]
    assert c3["free_rms_error_m"] < 0.8 * c2["free_rms_error_m"]


def test_operator_damping_is_the_stated_damping_ratio():
    """B_op = 2 zeta sqrt(K_op m_h), for the default and for a stiffer hand (--operator-stiffness)."""
    from exoframe.experiments.ablation import OPERATOR_DAMPING_RATIO, ablation_params

    for p in (AblationParams(), ablation_params(operator_stiffness_n_per_m=1500.0)):
        zeta = p.operator_damping_n_s_per_m / (2.0 * np.sqrt(p.operator_stiffness_n_per_m * p.master_mass_kg))
        assert zeta == pytest.approx(OPERATOR_DAMPING_RATIO, rel=1e-3)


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
