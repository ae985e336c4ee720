"""Sliding-rheostat calibration: the least-squares line L = a V + b and its quality (paper Fig. 10a).

The paper's calibration quality, used as the default acceptance thresholds: (1 - R^2) < 5e-5 and a sum of
squared residuals < 0.002 mm^2. A fit that misses them, has too few points, or whose voltages span too
little to determine a slope is refused with :class:`CalibrationError` naming the numbers.
"""

from __future__ import annotations

import csv
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from exoframe.exceptions import ExoframeError


class CalibrationError(ExoframeError, ValueError):
    """A calibration that cannot be accepted; the message gives the numbers and the limits."""


@dataclass(frozen=True)
class FitThresholds:
    """Acceptance limits of a rheostat fit (defaults: the paper's reported quality)."""

    max_one_minus_r2: float = 5e-5
    max_ssr_mm2: float = 0.002
    min_points: int = 5
    #: the voltages must span at least this much, V (a slope from a tiny span is noise)
    min_voltage_span_v: float = 0.5


@dataclass(frozen=True)
class RheostatFit:
    """L = slope * V + intercept, with its quality over the ``n`` calibration points."""

    slope_mm_per_v: float
    intercept_mm: float
    r2: float
    ssr_mm2: float
    max_residual_mm: float
    n: int
    voltage_span_v: float

    def length_mm(self, voltage_v):
        """Length(s), mm, for voltage(s), V."""
        return self.slope_mm_per_v * np.asarray(voltage_v, dtype=float) + self.intercept_mm

    def as_json(self, segment: str) -> dict:
        """The CLI's JSON record: segment, slope_mm_per_v, intercept_mm, r2, ssr_mm2, max_residual_mm, n."""
        d = asdict(self)
        d.pop("voltage_span_v")
        return {"segment": segment, **d}


def fit_rheostat(voltage_v, length_mm, thresholds: FitThresholds | None = None) -> RheostatFit:
    """Least-squares line through (V, L). Raises :class:`CalibrationError` on too few points or a degenerate
    voltage span (the quality thresholds are checked separately by :func:`check_fit`)."""
    th = thresholds or FitThresholds()
    v = np.asarray(voltage_v, dtype=float).ravel()
    L = np.asarray(length_mm, dtype=float).ravel()
    if v.shape != L.shape:
        raise CalibrationError(f"{v.size} voltages but {L.size} lengths; every point needs both")
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(L))):
        raise CalibrationError("non-finite voltage or length in the calibration data")
    if v.size < max(th.min_points, 2):
        raise CalibrationError(f"{v.size} calibration points; at least {max(th.min_points, 2)} are needed")
    span = float(v.max() - v.min())
    if not span >= th.min_voltage_span_v:
        raise CalibrationError(f"voltages span only {span:.4g} V ({v.min():.4g}-{v.max():.4g} V); at least "
                               f"{th.min_voltage_span_v:g} V is needed to determine the slope: step the slider "
                               "across its whole range")
    vm, lm = v.mean(), L.mean()
    dv = v - vm
    slope = float(dv @ (L - lm) / (dv @ dv))
    intercept = float(lm - slope * vm)
    res = L - (slope * v + intercept)
    ssr = float(res @ res)
    sst = float((L - lm) @ (L - lm))
    if sst == 0.0:
        raise CalibrationError("all lengths are equal: the slider did not move during the calibration")
    return RheostatFit(slope, intercept, 1.0 - ssr / sst, ssr, float(np.abs(res).max()), int(v.size), span)


def check_fit(fit: RheostatFit, thresholds: FitThresholds | None = None) -> None:
    """Raise :class:`CalibrationError` listing every threshold the fit misses, with the numbers."""
    th = thresholds or FitThresholds()
    problems = []
    if not (1.0 - fit.r2) < th.max_one_minus_r2:
        problems.append(f"1 - R^2 = {1.0 - fit.r2:.3g} (must be < {th.max_one_minus_r2:g})")
    if not fit.ssr_mm2 < th.max_ssr_mm2:
        problems.append(f"sum of squared residuals = {fit.ssr_mm2:.3g} mm^2 (must be < {th.max_ssr_mm2:g} mm^2)")
    if fit.n < th.min_points:
        problems.append(f"{fit.n} points (at least {th.min_points})")
    if problems:
        raise CalibrationError("calibration refused: " + "; ".join(problems)
                               + f"; max |residual| = {fit.max_residual_mm:.3g} mm over {fit.n} points")


def load_calibration_csv(path) -> tuple[np.ndarray, np.ndarray]:
    """(voltage_v, length_mm) arrays from a CSV with header ``voltage_v,length_mm``."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise CalibrationError(f"{path}: cannot read ({err.strerror})") from None
    rows = list(csv.DictReader(text.splitlines()))
    header = rows[0].keys() if rows else (text.splitlines()[0].split(",") if text.strip() else [])
    missing = {"voltage_v", "length_mm"} - {h.strip() for h in header}
    if missing:
        raise CalibrationError(f"{path}: missing column(s) {', '.join(sorted(missing))}; expected header "
                               "'voltage_v,length_mm'")
    v, L = [], []
    for i, row in enumerate(rows, start=2):
        row = {k.strip(): (x or "").strip() for k, x in row.items() if k is not None}
        try:
            v.append(float(row["voltage_v"]))
            L.append(float(row["length_mm"]))
        except ValueError:
            raise CalibrationError(f"{path}:{i}: not a number: {row['voltage_v']!r}, {row['length_mm']!r}") from None
        if not (math.isfinite(v[-1]) and math.isfinite(L[-1])):
            raise CalibrationError(f"{path}:{i}: non-finite value")
    return np.array(v), np.array(L)
