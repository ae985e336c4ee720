"""End-to-end metrics from trace rows, against closed forms: a known path, a known link delay, a known servo lag."""

import math

import numpy as np
import pytest

from exoframe.runtime.end_to_end import best_lag, end_to_end_metrics, round_trip_percentiles
from exoframe.runtime.trace import trace_columns

DT = 0.002
JOINTS = [f"j{k}" for k in range(7)]


def path(t):
    """A figure-eight in y-z (0.1 m wide, 0.5 Hz), m, (n, 3)."""
    w = 2 * math.pi * 0.5
    return np.column_stack([0.4 + 0 * t, 0.05 * np.sin(w * t), 0.025 * np.sin(2 * w * t) + 0.3])


def rows_for(n, delay_ticks, servo_lag_s, engaged_from=20):
    """Slave-group trace rows: the sample sent at t - delay reaches the mapping at t (target = S(t - delay)); the
    end-effector follows the scaled master pose S with the link delay plus a servo lag."""
    cols = trace_columns(None, JOINTS)
    idx = {c: i for i, c in enumerate(cols)}
    rows = np.zeros((n, len(cols)))
    t = np.arange(n) * DT
    rows[:, idx["t_s"]] = t
    tau = t - delay_ticks * DT
    rows[:, idx["sample_t_s"]] = tau
    rows[:, idx["target_x"]: idx["target_x"] + 3] = path(tau)
    rows[:, idx["ee_r_x"]: idx["ee_r_x"] + 3] = path(tau - servo_lag_s)
    rows[:engaged_from, idx["engaged"]] = 0.0
    rows[engaged_from:, idx["engaged"]] = 1.0
    return rows, idx, t


@pytest.mark.parametrize("delay_ticks, servo_lag_s", [(0, 0.0), (10, 0.0), (10, 0.0013), (3, 0.0071)])
def test_lag_and_error_at_the_same_instant_match_the_closed_form(delay_ticks, servo_lag_s):
    n = 1500
    rows, idx, t = rows_for(n, delay_ticks, servo_lag_s)
    m = end_to_end_metrics(rows, idx, DT)
    lag = delay_ticks * DT + servo_lag_s
    assert m["lag_ms"] == pytest.approx(lag * 1e3, abs=0.02)  # a hundredth of a tick
    # compared: the engaged ticks up to the last sample's send time (S is not known beyond it)
    use = (np.arange(n) >= 20) & (t <= t[-1] - delay_ticks * DT + 1e-12)
    err = np.linalg.norm(path(t[use] - lag) - path(t[use]), axis=1)
    assert m["ticks"] == use.sum()
    assert m["tracking_rms_m"] == pytest.approx(math.sqrt(np.mean(err ** 2)), rel=1e-6, abs=1e-9)
    assert m["tracking_max_m"] == pytest.approx(err.max(), rel=1e-6, abs=1e-9)
    assert m["lag_basis"] == "one_clock"


def test_a_link_delay_shows_end_to_end_but_not_in_servo_tracking():
    rows, idx, _ = rows_for(1500, 10, 0.0)
    ee = rows[:, idx["ee_r_x"]: idx["ee_r_x"] + 3]
    tgt = rows[:, idx["target_x"]: idx["target_x"] + 3]
    assert np.abs(ee - tgt).max() == 0.0  # the slave follows its target exactly
    m = end_to_end_metrics(rows, idx, DT)
    # 20 ms behind a path moving at up to ~0.16 m/s: millimetres, not zero
    assert m["tracking_rms_m"] > 1e-3 and m["lag_aligned_rms_m"] < 1e-9


def test_networked_slave_puts_master_times_on_its_clock():
    rows, idx, _ = rows_for(1500, 10, 0.0013)
    theta = 123.456
    rows[:, idx["sample_t_s"]] += theta  # the master's clock started earlier: master minus slave = theta
    m = end_to_end_metrics(rows, idx, DT, one_clock=False, clock_offset_s=theta)
    assert m["lag_ms"] == pytest.approx(21.3, abs=0.02) and m["lag_basis"] == "round_trip_offset"
    # no offset estimate: every delivery took the same 10 ticks here, so only the servo lag remains beyond the
    # fastest one
    m = end_to_end_metrics(rows, idx, DT, one_clock=False, clock_offset_s=None)
    assert m["lag_ms"] == pytest.approx(1.3, abs=0.02) and m["lag_basis"] == "fastest_delivery"


def test_re_engage_latches_separately_and_empty_traces_give_none():
    rows, idx, _ = rows_for(1000, 5, 0.0)
    rows[500:510, idx["engaged"]] = 0.0  # a clutch: two engaged stretches
    m = end_to_end_metrics(rows, idx, DT)
    assert m["lag_ms"] == pytest.approx(10.0, abs=0.02)
    assert m["ticks"] < 1000 - 20 - 10
    rows[:, idx["engaged"]] = 0.0
    assert end_to_end_metrics(rows, idx, DT)["tracking_rms_m"] is None
    assert end_to_end_metrics(np.empty((0, len(idx))), idx, DT)["lag_ms"] is None


def test_best_lag_sub_tick_on_a_sine():
    t = np.arange(3000) * DT
    f = lambda x: np.column_stack([np.sin(3.0 * x), np.cos(2.0 * x), 0 * x])  # noqa: E731
    lag, rms = best_lag(f(t), f(t - 0.0137), DT)
    assert lag == pytest.approx(0.0137, abs=2e-6)
    with pytest.raises(ValueError, match="one shape"):
        best_lag(f(t), f(t)[:-1], DT)


def test_round_trip_percentiles_match_numpy_on_the_raw_values():
    rng = np.random.default_rng(1)
    bin_s = 1e-5
    rt = np.rint(rng.gamma(4.0, 1e-3, 5000) / bin_s).astype(int)  # round trips in bins
    hist = np.bincount(rt, minlength=100_000)
    out = round_trip_percentiles(hist, bin_s)
    for name, q in (("p50", 50), ("p99", 99)):
        assert out[name] == pytest.approx(np.percentile(rt, q, method="inverted_cdf") * bin_s * 1e3, abs=1e-12)
    assert out["max"] == pytest.approx(rt.max() * bin_s * 1e3) and out["count"] == 5000
    empty = round_trip_percentiles(np.zeros(10, dtype=np.int64), bin_s)
    assert empty["p50"] is None and empty["count"] == 0
