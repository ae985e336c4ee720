"""Synthetic calibration data from a stated measurement model: the shipped ``tests/data`` samples.

The rheostat calibration (paper Fig. 10a) steps the slide 5 mm at a time across its range and records the
rheostat's voltage against the length. The samples model each part of that measurement, with values from
the parts' data sheets, not noise chosen to land on the paper's numbers:

* **the slide** (:class:`RheostatModel`): a linear potentiometer across ``supply_v`` = 5 V whose wiper
  voltage is ``(L - intercept) / slope`` plus its linearity error, a single bow (the usual shape of a track's
  resistance gradient) ``linearity * supply_v * sin(pi V / supply_v)`` with ``linearity`` = 0.1 % of full
  scale, a conductive-plastic track's independent-linearity tolerance (wire-wound tracks are 0.25-1 %);
* **the ADC**: 12 bits over 0 .. ``supply_v`` (ratiometric; LSB = 5 V / 4096 = 1.22 mV), input noise
  ``adc_noise_lsb`` = 1 LSB rms, each recorded voltage the mean of ``adc_averages`` = 16 conversions
  (each rounded to its code, so the quantisation is in the data);
* **the reference length**: set with a digital caliper, ``caliper_sigma_mm`` = 0.01 mm (1 sigma; such
  calipers are specified to +-0.02 mm), recorded to its 0.01 mm resolution.

With these a real 12-bit rheostat calibration gives 1 - R^2 ~ 1e-6, well inside the paper's 5e-5, but a sum
of squared residuals of a few 0.01 mm^2, above the paper's 0.002 mm^2 (reached only by a track an order of
magnitude more linear): :mod:`exoframe.calibration.rheostat` reports the paper's numbers beside the fit and
refuses only clearly unusable fits.

``python -m exoframe.calibration.samples DIR`` rewrites the samples (deterministic: fixed seeds).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exoframe.exo.geometry import FOREARM_RANGE_MM, UPPER_ARM_RANGE_MM

RANGES = {"upper": UPPER_ARM_RANGE_MM, "forearm": FOREARM_RANGE_MM}


@dataclass(frozen=True)
class RheostatModel:
    """The measurement model of one segment's calibration (module docstring); lengths mm, voltages V."""

    slope_mm_per_v: float
    intercept_mm: float
    supply_v: float = 5.0
    #: the track's independent linearity, fraction of full scale (conductive plastic: 0.1 %)
    linearity: float = 1e-3
    adc_bits: int = 12
    adc_noise_lsb: float = 1.0
    adc_averages: int = 16
    caliper_sigma_mm: float = 0.01
    caliper_resolution_mm: float = 0.01

    @property
    def lsb_v(self) -> float:
        """One ADC code, V."""
        return self.supply_v / (1 << self.adc_bits)

    def ideal_voltage_v(self, length_mm):
        """The wiper voltage of a perfectly linear track at ``length_mm``, V."""
        return (np.asarray(length_mm, dtype=float) - self.intercept_mm) / self.slope_mm_per_v

    def bow_v(self, ideal_v):
        """The track's linearity error at the ideal voltage ``ideal_v``, V (peak ``linearity * supply_v``)."""
        return self.linearity * self.supply_v * np.sin(math.pi * np.asarray(ideal_v, dtype=float) / self.supply_v)

    def voltage_noise_v(self) -> float:
        """The recorded voltage's noise from the ADC (noise and quantisation, averaged), V, 1 sigma."""
        return self.lsb_v * math.sqrt(self.adc_noise_lsb ** 2 + 1.0 / 12.0) / math.sqrt(self.adc_averages)

    def measure(self, length_mm, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """(recorded voltage V, recorded length mm) of the slide set to each of ``length_mm``."""
        true_len = np.asarray(length_mm, dtype=float) + rng.normal(0.0, self.caliper_sigma_mm, np.size(length_mm))
        ideal = self.ideal_voltage_v(true_len)
        wiper = ideal + self.bow_v(ideal)
        raw = wiper[:, None] + rng.normal(0.0, self.adc_noise_lsb * self.lsb_v, (wiper.size, self.adc_averages))
        codes = np.clip(np.rint(raw / self.lsb_v), 0, (1 << self.adc_bits) - 1)
        volts = codes.mean(axis=1) * self.lsb_v
        res = self.caliper_resolution_mm
        return volts, np.round(np.asarray(length_mm, dtype=float) / res) * res


#: the segments' models: slope and intercept put the segment's range at 0.5-4.5 V of the 5 V supply
MODELS = {"upper": RheostatModel(25.0, 267.5), "forearm": RheostatModel(20.0, 210.0)}


def calibration_sample(segment: str, step_mm: float = 5.0, seed: int = 10,
                       model: RheostatModel | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(voltage_v, length_mm) stepping ``step_mm`` across the segment's range (the paper's 5 mm steps),
    measured through ``model`` (default: the segment's :data:`MODELS` entry)."""
    m = model or MODELS[segment]
    lo, hi = RANGES[segment]
    rng = np.random.default_rng(seed)
    return m.measure(np.arange(lo, hi + 1e-9, step_mm), rng)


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
        p.write_text("voltage_v,length_mm\n" + "".join(f"{a:.6f},{b:.2f}\n" for a, b in zip(v, L)))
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
