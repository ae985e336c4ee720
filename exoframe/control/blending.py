"""Force-triggered blending of the operator's reference and the compliant one: eq. (14) and (15).

    alpha = alpha_low  (0.85)   if |F_ref| <  F_safe
            alpha_high (0.25)   if |F_ref| >= F_safe                          (14)
    q_d   = alpha q_d0 + (1 - alpha)(q_d0 + dq_ff) = q_d0 + (1 - alpha) dq_ff  (15)

With ``hysteresis_n`` = 0 (default) the switch is exactly eq. (14). With a band h > 0 the weight drops to
alpha_high when |F_ref| >= F_safe as before but returns to alpha_low only once |F_ref| < F_safe - h, so a
force hovering at the threshold does not make alpha (and q_d) chatter.
"""

from __future__ import annotations

import math

import numpy as np
from numba.extending import register_jitable


@register_jitable  # plain Python here; callable from compiled code too
def high_force(f_norm_n: float, was_high: bool, f_safe_n: float, hysteresis_n: float) -> bool:
    """The eq. (14) switch's next state for |F_ref| = ``f_norm_n`` (N): high at or above F_safe; once high,
    low again only below F_safe - hysteresis."""
    return (not f_norm_n < f_safe_n - hysteresis_n) if was_high else f_norm_n >= f_safe_n


class ForceTriggeredAlpha:
    """Eq. (14) with an optional hysteresis band (N); ``high_force`` is the latched state."""

    __slots__ = ("f_safe_n", "alpha_low", "alpha_high", "hysteresis_n", "high_force", "switches")

    def __init__(self, f_safe_n: float, alpha_low: float = 0.85, alpha_high: float = 0.25,
                 hysteresis_n: float = 0.0) -> None:
        if not f_safe_n > 0:
            raise ValueError(f"f_safe_n must be > 0 N, got {f_safe_n}")
        if not 0.0 <= hysteresis_n < f_safe_n:
            raise ValueError(f"hysteresis_n must be in [0, f_safe_n={f_safe_n}) N, got {hysteresis_n}")
        self.f_safe_n = float(f_safe_n)
        self.alpha_low = float(alpha_low)
        self.alpha_high = float(alpha_high)
        self.hysteresis_n = float(hysteresis_n)
        self.high_force = False
        #: number of alpha changes since reset (how much it chattered)
        self.switches = 0

    def reset(self) -> None:
        """Back to the low-force state."""
        self.high_force = False
        self.switches = 0

    def update(self, f_ref_n) -> float:
        """The weight alpha for this tick's force reference ``f_ref_n`` (3,), N (array or 3 floats)."""
        f0, f1, f2 = f_ref_n.tolist() if isinstance(f_ref_n, np.ndarray) else f_ref_n
        f = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
        high = high_force(f, self.high_force, self.f_safe_n, self.hysteresis_n)
        if high != self.high_force:
            self.switches += 1
            self.high_force = high
        return self.alpha_high if high else self.alpha_low


def blend_reference(alpha: float, q_d0: np.ndarray, dq_ff: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Eq. (15) into ``out``: alpha q_d0 + (1 - alpha)(q_d0 + dq_ff) = q_d0 + (1 - alpha) dq_ff."""
    np.multiply(dq_ff, 1.0 - alpha, out=out)
    out += q_d0
    return out
