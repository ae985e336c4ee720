"""The figure-eight experiment: lag estimator against a known delay, and a short run end to end."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from exoframe.experiments.figure8 import best_lag, run_figure8, table


def test_best_lag_recovers_a_known_sub_tick_delay():
    dt = 0.002
    t = np.arange(0, 4, dt)
    delay = 0.0213  # 10.65 ticks
    f = lambda tt: np.c_[0.05 * np.sin(np.pi * tt), 0.025 * np.sin(2 * np.pi * tt), np.zeros_like(tt)]  # noqa: E731
    lag, rms = best_lag(f(t), f(t - delay), dt)
    assert lag == pytest.approx(delay, abs=2e-4)
    assert rms < 2e-4  # within a fraction of a tick of motion


@pytest.mark.parametrize("mapping", ["scaled-pose"])
def test_short_run_writes_json_and_plot(tmp_path, mapping):
    pytest.importorskip("exoframe_pybullet")
    from exoframe.profile import load_profile

    profile = load_profile("profiles/demo.toml")
    doc = run_figure8(profile, mapping, None, duration_s=1.5, rate_hz=500.0, out_dir=tmp_path, link_delay_ticks=5)
    m = doc["results"][mapping]
    assert m["engaged_ticks"] > 500 and not m["faults"]
    for key in ("tracking_rms_m", "tracking_max_m", "lag_ms", "solve_us"):
        assert key in m
    assert m["solve_us"]["p50"] > 0 and m["solve_us"]["p99"] >= m["solve_us"]["p50"]
    assert math.isfinite(m["lag_ms"]) and 0 <= m["lag_ms"] < 200
    # the mapping + slave alone meet the bounds on the same master stream
    assert m["direct"]["tracking_rms_m"] <= 1e-3 and m["direct"]["tracking_max_m"] <= 3e-3
    pb = m["pybullet_ik"]
    assert pb["solve_us"]["p50"] > 0 and pb["pos_err_rms_m"] < 5e-3
    saved = json.loads((tmp_path / "figure8.json").read_text())
    assert saved["results"][mapping]["ticks"] == m["ticks"]
    assert (tmp_path / f"figure8_{mapping}.png").stat().st_size > 10_000
    assert mapping in table(doc) and "e2e lag" in table(doc)
    # beside the servo tracking, the operator's view: the 5-tick link delay shows in the end-to-end lag (within a
    # tick) and the haptic round trip is the in-process link's (2 d + 1) ticks
    assert saved["link_delay_ticks"] == 5
    assert abs(m["end_to_end"]["lag_ms"] - 10.0) <= 2.0 and m["lag_ms"] < 2.0
    assert m["haptic_round_trip_ms"]["p50"] == pytest.approx(22.0)
