"""The optional friction feed-forward of the master law (next to eq. 16): bounded, with a deadband.

    tau_f,i = sign(dq_i) * min(max_nm, fraction * (c_i + b_i |dq_i|) * r(|dq_i|)),
    r(s) = 0 for s <= deadband, (s - deadband) / deadband up to 1 beyond it

c_i, b_i: the device calibration's Coulomb and viscous friction. The term points along the joint's own motion
and is at most ``fraction`` (<= 1) of the friction the joint loses, so it can only make a moving joint
lighter, never start or speed up one: below the deadband (a joint at rest, encoder noise) it is zero. It is
added to eq. (16)'s torque before the safety envelope, which bounds it like every other torque.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from exoframe._kernels.common import F1


@nb.njit(nb.void(F1, F1, F1, nb.float64, nb.float64, nb.float64, F1), cache=True, nogil=True, boundscheck=False)
def add_friction_ff(dq, coulomb, viscous, deadband, fraction, max_nm, tau):
    """Add the feed-forward at joint speeds ``dq`` (rad/s) to ``tau`` (N m), in place."""
    for i in range(tau.shape[0]):
        s = abs(dq[i])
        if s <= deadband:
            continue
        r = min(1.0, (s - deadband) / deadband)
        f = min(max_nm, fraction * (coulomb[i] + viscous[i] * s) * r)
        tau[i] += f if dq[i] > 0.0 else -f


class FrictionFeedForward:
    """The term with its parameters bound: ``add(dq, tau)`` per tick (no allocation)."""

    def __init__(self, coulomb_nm, viscous_nm_s, deadband_rad_s: float, fraction: float, max_nm: float) -> None:
        self.coulomb = np.array(coulomb_nm, dtype=float)
        self.viscous = np.array(viscous_nm_s, dtype=float)
        if self.coulomb.shape != (7,) or self.viscous.shape != (7,) or np.any(self.coulomb < 0) \
                or np.any(self.viscous < 0):
            raise ValueError("friction feed-forward needs 7 non-negative Coulomb and viscous values")
        self.deadband, self.fraction, self.max_nm = float(deadband_rad_s), float(fraction), float(max_nm)

    def add(self, dq_rad_s: np.ndarray, tau_nm: np.ndarray) -> None:
        """tau_nm += the feed-forward at ``dq_rad_s`` (both (7,) float64)."""
        add_friction_ff(dq_rad_s, self.coulomb, self.viscous, self.deadband, self.fraction, self.max_nm, tau_nm)

    def __call__(self, dq_rad_s: np.ndarray) -> np.ndarray:
        """The term alone (allocates: for tools and tests)."""
        out = np.zeros(7)
        self.add(np.asarray(dq_rad_s, dtype=float), out)
        return out


def from_profile(profile):
    """The profile's feed-forward (its ``[device.friction_ff]`` and its calibration's friction), or None when
    disabled or without a calibration."""
    cfg = profile.device.friction_ff
    if not cfg.enabled:
        return None
    from exoframe.identification.calfile import active_model

    _, cal = active_model(profile)
    if cal is None:
        from exoframe.exceptions import ConfigError

        raise ConfigError("device.friction_ff.enabled needs a device calibration (device.calibration): the "
                          "friction comes from exoframe calibrate dynamics")
    return FrictionFeedForward(cal.coulomb_nm, np.maximum(cal.viscous_nm_s, 0.0), cfg.deadband_rad_s, cfg.fraction,
                               cfg.max_nm)
