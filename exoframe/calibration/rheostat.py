"""Sliding-rheostat calibration: the least-squares line L = a V + b and its quality (paper Fig. 10a).

The paper reports (1 - R^2) < 5e-5 and a sum of squared residuals < 0.002 mm^2 (:data:`PAPER_ONE_MINUS_R2`,
:data:`PAPER_SSR_MM2`); every fit is reported beside those numbers (:meth:`RheostatFit.paper_comparison`).
They are the paper's results, not a usability limit: a 12-bit ADC on a conductive-plastic track (0.1 %
linearity) gives an SSR of a few 0.01 mm^2 (:mod:`exoframe.calibration.samples`) and lengths good to
~0.1 mm. What is refused (:class:`CalibrationError`, naming the numbers) is a fit that is clearly unusable:

* fewer than ``min_points`` points, or voltages spanning less than ``min_voltage_span_v`` (no slope);
* voltages not strictly monotonic in length (a rheostat's output is: a reversal is a skipping wiper, a loose
  contact or swapped rows);
* 1 - R^2 above :data:`ONE_MINUS_R2_FLOOR` = 1e-3 (R^2 below 0.999). Since 1 - R^2 = SSR / SST and SST is
  about n span^2 / 12 for evenly stepped points, that is an RMS residual above ~0.9 mm over a 100 mm slide:
  the length sensing would then be as uncertain as the paper's whole 2.5 mm wearing-repeatability bound.

A lab that wants the paper's quality enforced sets ``max_one_minus_r2`` lower and ``max_ssr_mm2``
(``exoframe calibrate arm-length --max-one-minus-r2 5e-5 --max-ssr-mm2 0.002``).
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


#: the paper's calibration results (Fig. 10a): 1 - R^2 below this, and the sum of squared residuals, mm^2
PAPER_ONE_MINUS_R2 = 5e-5
PAPER_SSR_MM2 = 0.002
#: the default refusal floor: a fit with 1 - R^2 above this (R^2 < 0.999) is unusable (module docstring)
ONE_MINUS_R2_FLOOR = 1e-3


@dataclass(frozen=True)
class FitThresholds:
    """Acceptance limits of a rheostat fit (defaults: refuse only clearly unusable fits; module docstring)."""

    max_one_minus_r2: float = ONE_MINUS_R2_FLOOR
    #: None: no SSR limit (a lab may set one, e.g. the paper's 0.002 mm^2)
    max_ssr_mm2: float | None = None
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

    def paper_comparison(self) -> dict:
        """This fit beside the paper's results: ``{"paper_one_minus_r2_below", "paper_ssr_mm2_below",
        "one_minus_r2", "ssr_mm2", "within_paper_one_minus_r2", "within_paper_ssr"}``."""
        omr = 1.0 - self.r2
        return {"paper_one_minus_r2_below": PAPER_ONE_MINUS_R2, "paper_ssr_mm2_below": PAPER_SSR_MM2,
                "one_minus_r2": omr, "ssr_mm2": self.ssr_mm2,
                "within_paper_one_minus_r2": bool(omr < PAPER_ONE_MINUS_R2),
                "within_paper_ssr": bool(self.ssr_mm2 < PAPER_SSR_MM2)}

    def as_json(self, segment: str) -> dict:
        """The CLI's JSON record: segment, slope_mm_per_v, intercept_mm, r2, ssr_mm2, max_residual_mm, n, and
        ``paper`` (:meth:`paper_comparison`)."""
        d = asdict(self)
        d.pop("voltage_span_v")
        return {"segment": segment, **d, "paper": self.paper_comparison()}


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
    order = np.argsort(L, kind="stable")
    steps = np.diff(v[order])
    if not (np.all(steps > 0) or np.all(steps < 0)):
        k = int(np.flatnonzero(np.sign(steps) != np.sign(np.median(steps)))[0])
        a, b = order[k], order[k + 1]
        raise CalibrationError(f"voltage is not monotonic in length: {L[a]:.4g} mm reads {v[a]:.6g} V but "
                               f"{L[b]:.4g} mm reads {v[b]:.6g} V (points {a + 1} and {b + 1} of the data); a "
                               "rheostat's voltage rises (or falls) with every step: check the wiper contact and "
                               "the recorded rows")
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
        problems.append(f"1 - R^2 = {1.0 - fit.r2:.3g} (must be < {th.max_one_minus_r2:g}, i.e. R^2 > "
                        f"{1.0 - th.max_one_minus_r2:.6g})")
    if th.max_ssr_mm2 is not None and not fit.ssr_mm2 < th.max_ssr_mm2:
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
