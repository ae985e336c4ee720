"""Per-tick timing record: compute time and lateness into preallocated arrays, summarised at the end."""

from __future__ import annotations

import numpy as np


class TickStats:
    """Fixed-capacity ring of per-tick compute time (µs) and start lateness (µs); counts deadline misses.

    ``record`` is allocation-free; :meth:`summary` computes percentiles once at the end.
    """

    def __init__(self, capacity: int, dt_s: float) -> None:
        self.capacity = max(1, int(capacity))
        self.compute_us = np.zeros(self.capacity)
        self.late_us = np.zeros(self.capacity)
        self.n = 0
        self.deadline_us = dt_s * 1e6
        self.misses = 0

    def record(self, compute_us: float, late_us: float) -> None:
        i = self.n % self.capacity
        self.compute_us[i] = compute_us
        self.late_us[i] = late_us
        self.n += 1
        if compute_us + late_us > self.deadline_us:
            self.misses += 1

    @staticmethod
    def percentiles(x: np.ndarray) -> dict:
        if x.size == 0:
            return {"p50": 0.0, "p99": 0.0, "max": 0.0}
        p50, p99 = np.percentile(x, [50, 99])
        return {"p50": float(p50), "p99": float(p99), "max": float(x.max())}

    def summary(self) -> dict:
        k = min(self.n, self.capacity)
        return {"compute_us": self.percentiles(self.compute_us[:k]),
                "lateness_us": self.percentiles(self.late_us[:k]),
                "deadline_misses": int(self.misses), "ticks": int(self.n)}
