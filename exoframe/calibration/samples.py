"""Synthetic calibration data from a known line plus noise: the shipped ``tests/data`` samples.

``python -m exoframe.calibration.samples DIR`` rewrites them (deterministic: fixed seeds).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from exoframe.exo.geometry import FOREARM_RANGE_MM, UPPER_ARM_RANGE_MM

#: the known lines (slope mm/V, intercept mm) and length noise (mm, 1 sigma) of the samples
TRUE_LINES = {"upper": (25.0, 267.5, 0.004), "forearm": (20.0, 210.0, 0.004)}
RANGES = {"upper": UPPER_ARM_RANGE_MM, "forearm": FOREARM_RANGE_MM}


def calibration_sample(segment: str, step_mm: float = 5.0, seed: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """(voltage_v, length_mm) stepping ``step_mm`` across the segment's range (the paper's 5 mm steps)."""
    slope, intercept, noise = TRUE_LINES[segment]
    lo, hi = RANGES[segment]
    rng = np.random.default_rng(seed)
    length = np.arange(lo, hi + 1e-9, step_mm)
    volts = np.round((length - intercept) / slope, 6)
    return volts, np.round(length + rng.normal(0, noise, length.size), 5)


def repeatability_sample(n: int = 10, seed: int = 11) -> dict[str, np.ndarray]:
    """Lengths over ``n`` wearings of the paper's subject (upper arm 339 mm, forearm 256 mm), +-1 mm spread."""
    rng = np.random.default_rng(seed)
    return {"upper_arm": np.round(339.0 + rng.normal(0, 0.8, n), 2),
            "forearm": np.round(256.0 + rng.normal(0, 0.6, n), 2)}


def write_samples(directory) -> list[Path]:
    """Write the sample rheostat calibrations and repeatability CSVs into ``directory``; return their paths."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    out = []
    for seg, seed in (("upper", 10), ("forearm", 12)):
        v, L = calibration_sample(seg, seed=seed)
        p = d / f"rheostat_{seg}.csv"
        p.write_text("voltage_v,length_mm\n" + "".join(f"{a:.6f},{b:.5f}\n" for a, b in zip(v, L)))
        out.append(p)
    rep = repeatability_sample()
    p = d / "repeatability.csv"
    p.write_text("wearing,upper_arm_mm,forearm_mm\n" + "".join(
        f"{i + 1},{u:.2f},{f:.2f}\n" for i, (u, f) in enumerate(zip(rep["upper_arm"], rep["forearm"]))))
    out.append(p)
    return out


if __name__ == "__main__":
    for p in write_samples(sys.argv[1] if len(sys.argv) > 1 else "tests/data"):
        print(p)
