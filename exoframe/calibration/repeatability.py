"""Repeated-wearing length consistency (paper Fig. 10b): dL_i = L_i - L_ref against the first wearing."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exoframe.calibration.rheostat import CalibrationError

#: the paper's bound on |dL| over repeated wearings, mm
DEFAULT_BOUND_MM = 2.5
SEGMENTS = ("upper_arm", "forearm")


@dataclass(frozen=True)
class SegmentRepeatability:
    """One segment over the wearings: deviations from the first wearing and their statistics (mm)."""

    segment: str
    lengths_mm: tuple[float, ...]
    deviations_mm: tuple[float, ...]
    mean_mm: float
    std_mm: float
    max_abs_mm: float
    flagged_wearings: tuple[int, ...]  # 1-based wearing numbers with |dL| > bound


@dataclass(frozen=True)
class RepeatabilityResult:
    """Repeatability of both segments over the wearings, against the bound ``bound_mm`` (mm)."""

    segments: tuple[SegmentRepeatability, ...]
    bound_mm: float

    @property
    def ok(self) -> bool:
        """True when no wearing of any segment deviates by more than the bound."""
        return not any(s.flagged_wearings for s in self.segments)

    def as_json(self) -> dict:
        """The result as a JSON-ready dict: the bound, ``ok`` and per-segment lengths and statistics (mm)."""
        return {"bound_mm": self.bound_mm, "ok": self.ok,
                "segments": {s.segment: {"lengths_mm": list(s.lengths_mm), "deviations_mm": list(s.deviations_mm),
                                         "mean_mm": s.mean_mm, "std_mm": s.std_mm, "max_abs_mm": s.max_abs_mm,
                                         "flagged_wearings": list(s.flagged_wearings)}
                             for s in self.segments}}


def repeatability(lengths_by_segment: dict[str, np.ndarray], bound_mm: float = DEFAULT_BOUND_MM) -> RepeatabilityResult:
    """Deviations against the first wearing. The mean and std are over wearings 2..n (the first is 0 by
    definition); std is the sample standard deviation (ddof = 1; 0 with a single deviation)."""
    out = []
    for seg, vals in lengths_by_segment.items():
        L = np.asarray(vals, dtype=float)
        if L.size < 2:
            raise CalibrationError(f"{seg}: {L.size} wearing(s); at least 2 are needed to compare against the first")
        d = L - L[0]
        rest = d[1:]
        out.append(SegmentRepeatability(
            seg, tuple(map(float, L)), tuple(map(float, d)), float(rest.mean()),
            float(rest.std(ddof=1)) if rest.size > 1 else 0.0, float(np.abs(d).max()),
            tuple(int(i) + 1 for i in np.flatnonzero(np.abs(d) > bound_mm))))
    return RepeatabilityResult(tuple(out), float(bound_mm))


def load_repeatability_csv(path) -> dict[str, np.ndarray]:
    """Lengths per segment from a CSV with header ``wearing,upper_arm_mm,forearm_mm`` (one row per wearing,
    in wearing order; the first row is the reference L_ref)."""
    path = Path(path)
    try:
        rows = list(csv.DictReader(path.read_text(encoding="utf-8").splitlines()))
    except OSError as err:
        raise CalibrationError(f"{path}: cannot read ({err.strerror})") from None
    cols = {f"{s}_mm" for s in SEGMENTS}
    if not rows or not cols <= {k.strip() for k in rows[0].keys() if k}:
        raise CalibrationError(f"{path}: expected header 'wearing,upper_arm_mm,forearm_mm' and at least one row")
    data = {s: [] for s in SEGMENTS}
    for i, row in enumerate(rows, start=2):
        row = {k.strip(): (v or "").strip() for k, v in row.items() if k}
        for s in SEGMENTS:
            try:
                data[s].append(float(row[f"{s}_mm"]))
            except ValueError:
                raise CalibrationError(f"{path}:{i}: {s}_mm is not a number: {row[f'{s}_mm']!r}") from None
    return {s: np.array(v) for s, v in data.items()}
