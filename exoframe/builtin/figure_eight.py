"""The operator's intended hand path: a figure-eight (lemniscate of Gerono) with a smooth start.

    u(t) = (w/2) sin(phi),  v(t) = (w/4) sin(2 phi)

in a plane through ``centre``; ``phi`` ramps its rate from 0 to 2*pi*f over ``ramp_s`` (smoothstep), so
velocity starts at zero and the slave never sees a velocity step.
"""

from __future__ import annotations

import math

import numpy as np

_AXES = {"yz": (1, 2), "xy": (0, 1), "xz": (0, 2)}


class FigureEight:
    """Position and velocity of a figure-eight ``width_m`` wide at ``freq_hz``, in plane ``plane``."""

    def __init__(self, centre_m: np.ndarray, width_m: float = 0.1, freq_hz: float = 0.5,
                 plane: str = "yz", ramp_s: float = 1.0) -> None:
        if plane not in _AXES:
            raise ValueError(f"plane {plane!r}; allowed: {', '.join(_AXES)}")
        if not (width_m >= 0 and freq_hz >= 0 and ramp_s >= 0):
            raise ValueError("width_m, freq_hz and ramp_s must be >= 0")
        self.centre = np.array(centre_m, dtype=float)
        self.a = width_m / 2.0
        self.omega = 2.0 * math.pi * freq_hz
        self.ramp_s = ramp_s
        self.iu, self.iv = _AXES[plane]

    def phase(self, t_s: float) -> tuple[float, float]:
        """(phi, dphi/dt) at ``t_s``."""
        T = self.ramp_s
        if t_s <= 0:
            return 0.0, 0.0
        if T > 0 and t_s < T:
            x = t_s / T
            return self.omega * T * (x ** 3 - 0.5 * x ** 4), self.omega * (3 * x * x - 2 * x ** 3)
        return self.omega * (t_s - 0.5 * T), self.omega

    def sample(self, t_s: float, pos_out: np.ndarray, vel_out: np.ndarray) -> None:
        """Fill the hand position (3,) m and velocity (3,) m/s at ``t_s``."""
        phi, dphi = self.phase(t_s)
        pos_out[:] = self.centre
        vel_out.fill(0.0)
        pos_out[self.iu] += self.a * math.sin(phi)
        pos_out[self.iv] += 0.5 * self.a * math.sin(2 * phi)
        vel_out[self.iu] = self.a * math.cos(phi) * dphi
        vel_out[self.iv] = self.a * math.cos(2 * phi) * dphi
