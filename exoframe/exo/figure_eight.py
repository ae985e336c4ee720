"""The operator's intended hand path: a figure-eight (lemniscate of Bernoulli) with a smooth start.

    u = a cos(phi) / (1 + sin^2 phi),   v = a sin(phi) cos(phi) / (1 + sin^2 phi),   a = width / 2

in a plane through ``centre``, starting at the crossing point (phi = pi/2, the centre). The rate of ``phi``
ramps from 0 to 2*pi*f over ``ramp_s`` (smoothstep), so the hand starts at rest and the slave never sees a
velocity step. At 0.1 m wide and 0.5 Hz the path is 0.035 m tall and its peak speed is a*omega = 0.157 m/s,
inside the paper's 200 mm/s operator-side limit (a lemniscate of Gerono of the same width would peak at
0.222 m/s).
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

    @property
    def peak_speed_m_s(self) -> float:
        """Largest hand speed along the path, m/s (at the crossing point)."""
        return self.a * self.omega

    def phase(self, t_s: float) -> tuple[float, float]:
        """(phi, dphi/dt) at ``t_s``; phi starts at pi/2 (the crossing point)."""
        T = self.ramp_s
        if t_s <= 0:
            return 0.5 * math.pi, 0.0
        if T > 0 and t_s < T:
            x = t_s / T
            return 0.5 * math.pi + self.omega * T * (x ** 3 - 0.5 * x ** 4), self.omega * (3 * x * x - 2 * x ** 3)
        return 0.5 * math.pi + self.omega * (t_s - 0.5 * T), self.omega

    def sample(self, t_s: float, pos_out: np.ndarray, vel_out: np.ndarray) -> None:
        """Fill the hand position (3,) m and velocity (3,) m/s at ``t_s``."""
        phi, dphi = self.phase(t_s)
        s, c = math.sin(phi), math.cos(phi)
        den = 1.0 + s * s
        a = self.a
        pos_out[:] = self.centre
        vel_out.fill(0.0)
        pos_out[self.iu] += a * c / den
        pos_out[self.iv] += a * s * c / den
        du = -a * s * (3.0 - s * s) / (den * den)
        s2 = 2.0 * s * c
        dv = a * ((c * c - s * s) * den - 0.5 * s2 * s2) / (den * den)
        vel_out[self.iu] = du * dphi
        vel_out[self.iv] = dv * dphi
