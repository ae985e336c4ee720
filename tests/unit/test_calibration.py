"""Rheostat calibration (Fig. 10a), repeatability (Fig. 10b), storing fits in profiles, and the CLI."""

import argparse
import dataclasses
import json
import math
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
from exoframe.calibration.rheostat import ONE_MINUS_R2_FLOOR, PAPER_ONE_MINUS_R2, PAPER_SSR_MM2
from exoframe.calibration.samples import MODELS, RANGES, calibration_sample, repeatability_sample, write_samples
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
def test_fit_recovers_the_models_line(segment):
    v, L = load_calibration_csv(DATA / f"rheostat_{segment}.csv")
    fit = fit_rheostat(v, L)
    m = MODELS[segment]
    # the line a noiseless measurement through the model gives: its track's bow shifts the intercept (the bow is
    # symmetric about mid-track, so the slope is the ideal one); computed here from the model's closed form
    grid = np.linspace(*RANGES[segment], 2001)
    ideal = m.ideal_voltage_v(grid)
    a_ref, b_ref = np.polyfit(ideal + m.bow_v(ideal), grid, 1)
    # the data's noise: ADC (noise + quantisation, averaged) and the caliper, as a length, 1 sigma
    sigma_mm = math.hypot(m.voltage_noise_v() * m.slope_mm_per_v, m.caliper_sigma_mm)
    span_v = v.max() - v.min()
    se_slope = sigma_mm / (span_v * math.sqrt(len(v) / 12.0))  # least-squares slope standard error
    assert fit.slope_mm_per_v == pytest.approx(a_ref, abs=4 * se_slope)
    assert fit.intercept_mm == pytest.approx(b_ref, abs=4 * (sigma_mm / math.sqrt(len(v)) + se_slope * v.mean()))
    # residuals: the bow left after the line (closed form on the grid) plus the noise
    bow_left = grid - (a_ref * (ideal + m.bow_v(ideal)) + b_ref)
    assert fit.max_residual_mm < np.abs(bow_left).max() + 4 * sigma_mm
    check_fit(fit)
    # independent reference: numpy's polyfit and the textbook R^2
    a, b = np.polyfit(v, L, 1)
    res = L - (a * v + b)
    assert fit.slope_mm_per_v == pytest.approx(a, rel=1e-12)
    assert fit.ssr_mm2 == pytest.approx(res @ res, rel=1e-9)
    assert fit.r2 == pytest.approx(1 - (res @ res) / np.sum((L - L.mean()) ** 2), rel=1e-12)
    # beside the paper's results: a 0.1 % track meets the paper's 1 - R^2 but not its SSR
    cmp = fit.paper_comparison()
    assert cmp["paper_one_minus_r2_below"] == PAPER_ONE_MINUS_R2 and cmp["paper_ssr_mm2_below"] == PAPER_SSR_MM2
    assert cmp["within_paper_one_minus_r2"] and not cmp["within_paper_ssr"]


def test_sample_voltages_follow_the_stated_adc_and_noise_model():
    m = MODELS["upper"]
    lengths = np.arange(*RANGES["upper"], 5.0)
    dev = []
    for seed in range(40):  # 40 calibrations x 20 points
        v, L = m.measure(lengths, np.random.default_rng(1000 + seed))
        # a mean of 16 codes: a multiple of LSB / 16
        codes16 = v / m.lsb_v * m.adc_averages
        assert np.allclose(codes16, np.rint(codes16), atol=1e-6)
        assert np.allclose(L, lengths)  # the caliper reading is the nominal step, to its 0.01 mm resolution
        dev.append(v - (m.ideal_voltage_v(L) + m.bow_v(m.ideal_voltage_v(L))))
    dev = np.concatenate(dev)
    # the recorded voltage minus the model's noiseless voltage: the ADC noise plus the caliper's length error
    # seen as a voltage (independent, so their variances add), zero mean
    sigma = math.hypot(m.voltage_noise_v(), m.caliper_sigma_mm / m.slope_mm_per_v)
    n = dev.size
    assert abs(dev.mean()) < 4 * sigma / math.sqrt(n)
    # the sample std of n normal values has a relative standard error of 1/sqrt(2(n-1)) (2.5 % here)
    assert dev.std(ddof=1) == pytest.approx(sigma, rel=4 / math.sqrt(2 * (n - 1)))
    # the bow: its peak is the track's stated 0.1 % of the 5 V full scale
    assert m.bow_v(m.supply_v / 2) == pytest.approx(1e-3 * 5.0)


def test_ssr_limit_is_optional_and_stricter_labs_can_set_it():
    v, L = calibration_sample("upper")
    fit = fit_rheostat(v, L)
    assert fit.ssr_mm2 > PAPER_SSR_MM2  # a real 0.1 % track
    check_fit(fit)  # accepted by default: lengths good to ~0.1 mm
    with pytest.raises(CalibrationError, match=r"sum of squared residuals = .* mm\^2 \(must be < 0.002"):
        check_fit(fit, FitThresholds(max_ssr_mm2=PAPER_SSR_MM2))


def test_low_r2_is_refused_at_the_documented_floor():
    # a track far from linear (a 5 % bow: a wrong part, or a worn track), still monotonic
    bent = dataclasses.replace(MODELS["upper"], linearity=0.05)
    fit = fit_rheostat(*calibration_sample("upper", model=bent))
    assert 1 - fit.r2 > ONE_MINUS_R2_FLOOR
    with pytest.raises(CalibrationError, match=r"1 - R\^2 = .* \(must be < 0.001, i.e. R\^2 > 0.999\)"):
        check_fit(fit)
    # the floor sits between that and a usable fit: a wire-wound track's 1 % passes
    check_fit(fit_rheostat(*calibration_sample("upper", model=dataclasses.replace(MODELS["upper"], linearity=0.01))))


def test_non_monotonic_data_is_refused():
    v, L = calibration_sample("forearm")
    v = v.copy()
    v[[6, 7]] = v[[7, 6]]  # two rows swapped: the voltage falls between 250 and 255 mm
    with pytest.raises(CalibrationError, match=r"not monotonic in length: 250 mm reads .* but 255 mm reads"):
        fit_rheostat(v, L)
    fit_rheostat(np.sort(v), L)  # in order again: accepted
    fit = fit_rheostat(5.0 - np.sort(v), L)  # a falling voltage (the track wired the other way) is monotonic too
    assert fit.slope_mm_per_v < 0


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
    assert set(rec) == {"segment", "slope_mm_per_v", "intercept_mm", "r2", "ssr_mm2", "max_residual_mm", "n", "paper"}
    assert rec["paper"]["paper_ssr_mm2_below"] == PAPER_SSR_MM2 and rec["paper"]["ssr_mm2"] == rec["ssr_mm2"]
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
    L = L + 0.3 * (L - 260.0) ** 2 / 40.0  # unusable: a length error growing to ~5 mm, R^2 below the floor
    data = tmp_path / "noisy.csv"
    data.write_text("voltage_v,length_mm\n" + "".join(f"{a},{b}\n" for a, b in zip(v, L)))
    rc = _run(["calibrate", "arm-length", "--data", str(data), "--segment", "forearm", "--profile", str(prof),
               "--no-plot"])
    err = capsys.readouterr().err
    assert rc == 1 and "refused" in err and "R^2 > 0.999" in err
    assert prof.read_bytes() == before
    # the shipped sample passes by default, and is refused when a lab asks for the paper's SSR
    rc = _run(["calibrate", "arm-length", "--data", str(DATA / "rheostat_forearm.csv"), "--segment", "forearm",
               "--profile", str(prof), "--no-plot", "--max-ssr-mm2", "0.002"])
    assert rc == 1 and "0.002" in capsys.readouterr().err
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
