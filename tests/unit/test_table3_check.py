"""exoframe.testing.check_table3_directions: the force-loop margins, on hand-built results (the 2.4 s pybullet
figures of docs/control.md, then each broken in one place)."""

import copy

import pytest

from exoframe.exceptions import ConformanceError
from exoframe.testing import check_table3_directions

ROW = {"faults": 0, "contact_ticks": 600, "free_ticks": 500}
GOOD = {
    "C0": dict(ROW, peak_force_n=29.2, rms_force_n=15.5, free_rms_error_m=0.71e-3, sustained_peak_n=22.9,
               first_touch_peak_n=29.2),
    "C1": dict(ROW, peak_force_n=29.2, rms_force_n=8.6, free_rms_error_m=1.05e-3, sustained_peak_n=12.7,
               first_touch_peak_n=29.2),
    "C2": dict(ROW, peak_force_n=27.3, rms_force_n=7.4, free_rms_error_m=3.15e-3, sustained_peak_n=10.7,
               first_touch_peak_n=27.3),
    "C3": dict(ROW, peak_force_n=33.2, rms_force_n=7.6, free_rms_error_m=1.28e-3, sustained_peak_n=10.7,
               first_touch_peak_n=33.2),
}


def test_the_measured_directions_pass():
    out = check_table3_directions(GOOD)
    assert out["sustained_peak_n"]["C3"] == 10.7


@pytest.mark.parametrize("cfg, key, value, words", [
    ("C3", "sustained_peak_n", 1.2 * 10.7, "sustained peak: C3"),
    ("C1", "rms_force_n", 0.75 * 15.5, "C1 RMS force"),
    ("C0", "free_rms_error_m", 1.6e-3, "C2 free-space error"),  # C2 then below 2 x C0
    ("C3", "free_rms_error_m", 0.65 * 3.15e-3, "C3 free-space error"),
    ("C0", "faults", 1, "C0: faults 1"),
    ("C2", "peak_force_n", 61.0, "C2: peak 61.0 N"),
])
def test_each_margin_fails_by_name(cfg, key, value, words):
    bad = copy.deepcopy(GOOD)
    bad[cfg][key] = value
    with pytest.raises(ConformanceError, match=words):
        check_table3_directions(bad, "hand-built")
