"""Live arm-length updates: rheostat voltages -> fit -> the model's prismatic joints, within a tolerance."""

import math

import numpy as np
import pytest

from exoframe.bench.exo import bench_exo
from exoframe.exo import dh
from exoframe.exo.arm_length import LiveArmLength
from exoframe.exo.model import ExoModel
from exoframe.profile import new_profile, update_profile


@pytest.fixture()
def exo():
    return ExoModel(339.0, 256.0)


def _hand_down(exo):
    exo.update(np.zeros(7))
    return -exo.ee_pos_m[2] - dh.HAND_M  # upper + forearm, m


def test_voltages_apply_the_fit_and_move_the_model(exo):
    live = LiveArmLength(exo, (25.0, 267.5), (20.0, 210.0), tolerance_mm=0.5)
    assert live.update_from_voltages(3.0, 2.5)  # 342.5 mm, 260 mm
    assert live.upper_arm_mm == pytest.approx(342.5) and live.forearm_mm == pytest.approx(260.0)
    assert exo.upper_arm_mm == pytest.approx(342.5)
    assert _hand_down(exo) == pytest.approx(0.3425 + 0.260, abs=1e-12)
    assert live.changes == 1


def test_changes_within_tolerance_are_ignored(exo):
    live = LiveArmLength(exo, tolerance_mm=0.5)
    assert not live.update_from_lengths_mm(339.4, 255.6)
    assert exo.upper_arm_mm == 339.0 and live.changes == 0
    assert live.update_from_lengths_mm(339.6, 256.0)  # one segment beyond: both applied
    assert exo.upper_arm_mm == pytest.approx(339.6)
    # the reference is the applied value: creeping by < tol per tick still gets applied once it adds up
    changed = [live.update_from_lengths_mm(339.6 + 0.2 * k, 256.0) for k in range(1, 6)]
    assert changed == [False, False, True, False, False]


def test_bad_measurements_never_reach_the_model(exo):
    live = LiveArmLength(exo, (25.0, 267.5), None)
    before = _hand_down(exo)
    assert not live.update_from_lengths_mm(400.0, 256.0)
    assert not live.update_from_lengths_mm(math.nan, 256.0)
    assert not live.update_from_voltages(3.0, 2.0)  # no forearm fit: NaN length
    assert not live.update_from_lengths_m(np.array([np.nan, np.nan]))  # MasterState without sensors
    assert live.rejected == 4 and live.changes == 0
    assert _hand_down(exo) == pytest.approx(before, abs=1e-15)


def test_from_profile_uses_the_stored_fits(exo):
    prof = new_profile("t", 339.0, 256.0)
    cal = {"slope_mm_per_v": 25.0, "intercept_mm": 267.5, "r2": 0.99999, "ssr_mm2": 0.001,
           "max_residual_mm": 0.01, "n": 21, "date": "2026-01-01"}
    arm = prof.arm.model_dump()
    arm["upper_calibration"] = cal
    prof = update_profile(prof, arm=arm)
    live = LiveArmLength.from_profile(exo, prof)
    assert live.lengths_from_voltages(2.0, 1.0)[0] == pytest.approx(317.5)
    assert math.isnan(live.lengths_from_voltages(2.0, 1.0)[1])


def test_bench_exo_reports_percentiles():
    res = bench_exo(200)
    for key in ("update", "arm_length_update"):
        assert 0 < res[key]["p50_us"] <= res[key]["p99_us"]
