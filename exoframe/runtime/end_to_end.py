"""End-to-end metrics: what the operator's hand did against what the slave's hand did, at the same instant.

The servo-tracking metric (:func:`exoframe.runtime.trace.tracking_metrics`) compares the slave end-effector
with the target the slave was given on the same tick. That target is the scaled master pose (eq. 5) of the
*sample the slave had*, so a link delay does not show there at all. Here the comparison is made on one time
axis: the trace's ``sample_t_s`` column says when (master clock) the master sent the sample each ``target_*``
row was mapped from, so the rows give the scaled master pose S(tau) as a function of the master's time tau.
Sampled at each tick's own time t (linear interpolation between the samples' send times) it is the scaled
master pose at that instant, compared with the slave end-effector ``ee_r`` of the same tick:

* ``tracking_rms_m`` / ``tracking_max_m``: RMS / max of ``|ee_r(t) - S(t)|`` over the engaged ticks where
  S(t) is known (from the first engaged sample to the last one received), m;
* ``lag_ms``: the delay d that best aligns the two paths, ``ee_r(t) ~ S(t - d)``: the integer lag of least
  mean squared distance (the peak of their cross-correlation, ``E|a|^2 + E|b|^2 - 2 E[a . b]``), refined
  between ticks by the parabola through the mean squared distances at the three best integer lags (exact for
  a path of constant velocity over those ticks);
* ``lag_aligned_rms_m``: the RMS distance at the best integer lag (what remains once the delay is taken out);
* ``ticks``: the ticks compared; ``lag_basis``: how the master's send times were put on the slave's clock:
  ``"one_clock"`` when master and slave share the clock (an in-process session); ``"round_trip_offset"`` for a
  networked slave station, by the link's NTP-style clock offset (:class:`exoframe.link.health.ClockOffset`,
  master minus slave clock, from the smallest round trip: good to half that round trip's asymmetry);
  ``"fastest_delivery"`` when no offset estimate exists, by the smallest observed ``t - sample_t_s``: the lag
  is then what exceeds the fastest sample's delivery (the transport minimum and the stations' tick phase are
  not in it).

:func:`round_trip_percentiles` turns the master station's round-trip histogram (``haptic_round_trip_ms``) into
its p50 / p99.
"""

from __future__ import annotations

import math

import numpy as np

#: the longest delay :func:`end_to_end_metrics` looks for, s
MAX_LAG_S = 0.5
#: fewest compared ticks for a lag estimate
MIN_TICKS = 10


def best_lag(reference: np.ndarray, actual: np.ndarray, dt_s: float,
             max_lag_s: float = MAX_LAG_S) -> tuple[float, float]:
    """``(lag_s, rms_m)``: the delay d (s, >= 0) minimising the mean squared ``|actual(t) - reference(t - d)|``
    over two paths sampled every ``dt_s`` on the same ticks ((n, 3) each, m), refined between ticks by a
    parabola through the three best integer lags; ``rms_m`` is the RMS distance at the best integer lag."""
    ref = np.asarray(reference, dtype=float)
    act = np.asarray(actual, dtype=float)
    if ref.shape != act.shape or ref.ndim != 2:
        raise ValueError(f"best_lag: reference and actual must be (n, k) arrays of one shape, got {ref.shape} and "
                         f"{act.shape}")
    n = len(ref)
    kmax = int(min(max_lag_s / dt_s, n // 2))
    mse = np.empty(kmax + 1)
    for k in range(kmax + 1):
        d = act[k:] - ref[: n - k]
        mse[k] = float(np.mean(np.sum(d * d, axis=1)))
    k = int(np.argmin(mse))
    frac = 0.0
    if 0 < k < kmax:
        a, b, c = mse[k - 1], mse[k], mse[k + 1]
        den = a - 2.0 * b + c
        if den > 0:
            frac = 0.5 * (a - c) / den
    return (k + frac) * dt_s, math.sqrt(mse[k])


def _segments(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[(start, stop), ...]`` of the runs of True in ``mask``."""
    d = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def end_to_end_metrics(rows: np.ndarray, index: dict, dt_s: float, one_clock: bool = True,
                       clock_offset_s: float | None = None, max_lag_s: float = MAX_LAG_S) -> dict:
    """The end-to-end metrics (module docstring) from a trace's rows (:meth:`TraceWriter.rows` / ``.index``;
    needs the slave group). ``one_clock``: master and slave times share the clock (in-process session);
    False for a networked slave station, with ``clock_offset_s`` its link's estimate of the master's clock minus
    its own, s (None: none yet). Values are None when no engaged tick can be compared."""
    if one_clock:
        basis = "one_clock"
    else:
        basis = "round_trip_offset" if clock_offset_s is not None and math.isfinite(clock_offset_s) else \
            "fastest_delivery"
    empty = {"tracking_rms_m": None, "tracking_max_m": None, "lag_ms": None, "lag_aligned_rms_m": None,
             "ticks": 0, "lag_basis": basis}
    if rows.shape[0] == 0 or "sample_t_s" not in index:
        return empty
    t = rows[:, index["t_s"]]
    tau = rows[:, index["sample_t_s"]]
    target = rows[:, index["target_x"]: index["target_x"] + 3]
    ee = rows[:, index["ee_r_x"]: index["ee_r_x"] + 3]
    ok = ((rows[:, index["engaged"]] > 0.5) & np.isfinite(tau) & np.isfinite(t)
          & np.isfinite(target).all(axis=1) & np.isfinite(ee).all(axis=1))
    if not ok.any():
        return empty
    if basis == "one_clock":
        offset = 0.0
    elif basis == "round_trip_offset":
        offset = -float(clock_offset_s)  # master time -> slave time
    else:
        offset = float(np.min(t[ok] - tau[ok]))
    errs, best = [], None
    for a, b in _segments(ok):  # one latch per engaged stretch: S is continuous only inside one
        tau_s, first = np.unique(tau[a:b] + offset, return_index=True)  # a sample mapped on several ticks: once
        if len(tau_s) < 2:
            continue
        s_pts = target[a:b][first]
        ts = t[a:b]
        inside = (ts >= tau_s[0]) & (ts <= tau_s[-1])
        if not inside.any():
            continue
        s_now = np.column_stack([np.interp(ts[inside], tau_s, s_pts[:, k]) for k in range(3)])
        ee_now = ee[a:b][inside]
        errs.append(np.linalg.norm(ee_now - s_now, axis=1))
        if best is None or len(s_now) > len(best[0]):
            best = (s_now, ee_now)
    if not errs:
        return empty
    err = np.concatenate(errs)
    out = dict(empty, tracking_rms_m=float(np.sqrt(np.mean(err ** 2))), tracking_max_m=float(err.max()),
               ticks=int(err.size))
    if best is not None and len(best[0]) >= MIN_TICKS:
        lag_s, rms = best_lag(best[0], best[1], dt_s, max_lag_s)
        out["lag_ms"], out["lag_aligned_rms_m"] = lag_s * 1e3, rms
    return out


def round_trip_percentiles(hist: np.ndarray, bin_s: float, overflow: int = 0) -> dict:
    """``{"p50", "p99", "max", "count", "resolution_ms", "over_range"}`` (ms) of a histogram of round trips whose
    bin ``i`` counts round trips rounded to ``i * bin_s``; ``over_range``: round trips outside the histogram's
    range (the percentiles count them as its last bin; ``max`` is the largest one inside it). None values
    without any round trip."""
    inside = np.asarray(hist, dtype=np.int64)
    counts = inside.copy()
    counts[-1] += int(overflow)
    total = int(counts.sum())
    out = {"p50": None, "p99": None, "max": None, "count": total, "resolution_ms": bin_s * 1e3,
           "over_range": int(overflow)}
    if total == 0:
        return out
    cum = np.cumsum(counts)
    for name, q in (("p50", 0.50), ("p99", 0.99)):
        # the smallest round trip with at least q of them at or below it (nearest-rank percentile)
        out[name] = float(np.searchsorted(cum, math.ceil(q * total)) * bin_s * 1e3)
    nz = np.flatnonzero(inside)
    out["max"] = float(nz[-1] * bin_s * 1e3) if nz.size else None
    return out
