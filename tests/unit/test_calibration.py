"""Rheostat calibration (Fig. 10a), repeatability (Fig. 10b), storing fits in profiles, and the CLI."""

import argparse
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from exoframe.calibration import (
    CalibrationError,
    FitThresholds,
    check_fit,
    fit_rheostat,
    load_calibration_csv,
    repeatability,
)
from exoframe.calibration.repeatability import load_repeatability_csv
from exoframe.calibration.samples import TRUE_LINES, calibration_sample, repeatability_sample, write_samples
from exoframe.cli import calibrate_cmd
from exoframe.profile import load_profile, new_profile, save_profile

DATA = Path(__file__).resolve().parents[1] / "data"


def _run(argv):
    parser = argparse.ArgumentParser()
    calibrate_cmd.add_parser(parser.add_subparsers())
    args = parser.parse_args(argv)
    return args.func(args)


def test_shipped_samples_are_the_generated_ones(tmp_path):
    for p in write_samples(tmp_path):
        assert p.read_text() == (DATA / p.name).read_text(), f"tests/data/{p.name} is stale"


@pytest.mark.parametrize("segment", ["upper", "forearm"])
def test_fit_recovers_the_known_line(segment):
    v, L = load_calibration_csv(DATA / f"rheostat_{segment}.csv")
    fit = fit_rheostat(v, L)
    slope, intercept, noise = TRUE_LINES[segment]
    assert fit.slope_mm_per_v == pytest.approx(slope, abs=1e-3)
    assert fit.intercept_mm == pytest.approx(intercept, abs=5e-3)
    assert fit.n == len(v) and fit.max_residual_mm < 5 * noise
    check_fit(fit)  # the paper's quality
    # independent reference: numpy's polyfit and the textbook R^2
    a, b = np.polyfit(v, L, 1)
    res = L - (a * v + b)
    assert fit.slope_mm_per_v == pytest.approx(a, rel=1e-12)
    assert fit.ssr_mm2 == pytest.approx(res @ res, rel=1e-9)
    assert fit.r2 == pytest.approx(1 - (res @ res) / np.sum((L - L.mean()) ** 2), rel=1e-12)


def test_noisy_fit_is_refused_with_the_numbers():
    v, L = calibration_sample("upper")
    L = L + np.random.default_rng(3).normal(0, 0.05, L.size)  # 50 um noise: SSR ~ 0.05 mm^2
    fit = fit_rheostat(v, L)
    with pytest.raises(CalibrationError, match=r"sum of squared residuals = .* mm\^2 \(must be < 0.002"):
        check_fit(fit)
    check_fit(fit, FitThresholds(max_ssr_mm2=1.0, max_one_minus_r2=1e-3))  # configurable


def test_too_few_points_and_degenerate_span_are_refused():
    with pytest.raises(CalibrationError, match="at least 5"):
        fit_rheostat([1, 2, 3], [300, 310, 320])
    with pytest.raises(CalibrationError, match="span only"):
        fit_rheostat([1.0, 1.01, 1.02, 1.03, 1.04, 1.05], [300, 301, 302, 303, 304, 305])
    with pytest.raises(CalibrationError, match="lengths"):
        fit_rheostat([1, 2], [1])


def test_bad_csv_is_named(tmp_path):
    p = tmp_path / "c.csv"
    p.write_text("volts,mm\n1,2\n")
    with pytest.raises(CalibrationError, match="missing column"):
        load_calibration_csv(p)
    p.write_text("voltage_v,length_mm\n1,abc\n")
    with pytest.raises(CalibrationError, match=r"c.csv:2: not a number"):
        load_calibration_csv(p)


def test_repeatability_against_the_first_wearing():
    data = {"upper_arm": np.array([339.0, 339.5, 338.0, 342.0]), "forearm": np.array([256.0, 256.1, 255.9, 256.0])}
    res = repeatability(data)
    up, fo = res.segments
    assert up.deviations_mm == (0.0, 0.5, -1.0, 3.0)
    assert up.mean_mm == pytest.approx(2.5 / 3)
    assert up.std_mm == pytest.approx(np.std([0.5, -1.0, 3.0], ddof=1))
    assert up.max_abs_mm == 3.0 and up.flagged_wearings == (4,)
    assert fo.flagged_wearings == () and not res.ok
    assert repeatability(load_repeatability_csv(DATA / "repeatability.csv")).ok
    with pytest.raises(CalibrationError, match="at least 2"):
        repeatability({"upper_arm": [339.0]})


def test_cli_arm_length_stores_fit_and_keeps_history(tmp_path, capsys):
    prof = tmp_path / "op.toml"
    save_profile(new_profile("op", 339.0, 256.0), prof)
    argv = ["calibrate", "arm-length", "--data", str(DATA / "rheostat_upper.csv"), "--segment", "upper",
            "--profile", str(prof), "--json", "--plot", str(tmp_path / "fit.png")]
    assert _run(argv) == 0
    rec = json.loads(capsys.readouterr().out)
    assert set(rec) == {"segment", "slope_mm_per_v", "intercept_mm", "r2", "ssr_mm2", "max_residual_mm", "n"}
    assert rec["segment"] == "upper" and rec["n"] == 21
    assert (tmp_path / "fit.png").stat().st_size > 1000
    p1 = load_profile(prof)
    assert p1.arm.upper_calibration.slope_mm_per_v == pytest.approx(rec["slope_mm_per_v"])
    assert p1.arm.calibration_history == []
    assert _run(argv) == 0  # a second calibration: the first moves to the history
    p2 = load_profile(prof)
    assert len(p2.arm.calibration_history) == 1
    assert p2.arm.calibration_history[0]["segment"] == "upper"
    assert p2.arm.calibration_history[0]["slope_mm_per_v"] == pytest.approx(rec["slope_mm_per_v"])
    assert tomllib.loads(prof.read_text())["arm"]["upper_calibration"]["n"] == 21
    assert list(tmp_path.glob(".op.toml.*")) == []  # no temp file left behind


def test_cli_refuses_a_bad_fit_and_leaves_the_profile_alone(tmp_path, capsys):
    prof = tmp_path / "op.toml"
    save_profile(new_profile("op"), prof)
    before = prof.read_bytes()
    v, L = calibration_sample("forearm")
    L = L + np.random.default_rng(4).normal(0, 0.05, L.size)
    data = tmp_path / "noisy.csv"
    data.write_text("voltage_v,length_mm\n" + "".join(f"{a},{b}\n" for a, b in zip(v, L)))
    rc = _run(["calibrate", "arm-length", "--data", str(data), "--segment", "forearm", "--profile", str(prof),
               "--no-plot"])
    err = capsys.readouterr().err
    assert rc == 1 and "refused" in err and "0.002" in err
    assert prof.read_bytes() == before


def test_cli_repeatability(tmp_path, capsys):
    assert _run(["calibrate", "repeatability", "--data", str(DATA / "repeatability.csv"), "--json",
                 "--plot", str(tmp_path / "rep.png")]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["ok"] and set(rec["segments"]) == {"upper_arm", "forearm"}
    ref = repeatability_sample()
    assert rec["segments"]["forearm"]["max_abs_mm"] == pytest.approx(np.abs(ref["forearm"] - ref["forearm"][0]).max())
    bad = tmp_path / "bad.csv"
    bad.write_text("wearing,upper_arm_mm,forearm_mm\n1,339,256\n2,342.6,256\n")
    assert _run(["calibrate", "repeatability", "--data", str(bad), "--no-plot"]) == 1
    assert "FLAGGED wearings [2]" in capsys.readouterr().out
