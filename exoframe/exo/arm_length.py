"""Live arm length: measured rheostat voltages (or lengths) -> the model's two prismatic joints, per tick.

The paper's pipeline (Fig. 6): voltage -> length through the calibration line L = a V + b -> the J3-J4 and
J4-J5 spacings of the model, online, with no restart. :class:`LiveArmLength` does the per-tick part with no
allocation and no I/O; the session logs an event whenever :meth:`LiveArmLength.update_from_voltages` (or
``update_from_lengths_mm``) returns True.
"""

from __future__ import annotations

import math

from exoframe.exo.geometry import FOREARM_RANGE_MM, UPPER_ARM_RANGE_MM


class LiveArmLength:
    """Applies measured arm lengths to an :class:`~exoframe.exo.model.ExoModel` when they change enough.

    Args:
        exo: the model to update.
        upper_fit_mm_per_v, forearm_fit_mm_per_v: (slope mm/V, intercept mm) of each segment's rheostat
            fit (the profile's ``arm.upper_calibration`` / ``forearm_calibration``); None = that segment
            gets lengths, not voltages.
        tolerance_mm: a segment whose measured length differs from the applied one by more than this is
            applied (both segments are then set together); smaller changes are ignored (sensor noise).

    A measurement that is NaN or outside the mechanism's adjustable range never reaches the model: it is
    counted in ``rejected`` (the last one kept in ``last_rejected_mm``) and the call returns False; it does
    not raise, so a glitch cannot stop a running loop. ``changes`` counts applied updates.
    """

    __slots__ = ("exo", "_a_u", "_b_u", "_a_f", "_b_f", "tolerance_mm", "upper_arm_mm", "forearm_mm",
                 "changes", "rejected", "last_rejected_mm")

    def __init__(self, exo, upper_fit_mm_per_v: tuple[float, float] | None = None,
                 forearm_fit_mm_per_v: tuple[float, float] | None = None, tolerance_mm: float = 0.5) -> None:
        if not tolerance_mm >= 0:
            raise ValueError(f"tolerance_mm {tolerance_mm}: must be >= 0")
        self.exo = exo
        self._a_u, self._b_u = upper_fit_mm_per_v if upper_fit_mm_per_v is not None else (math.nan, math.nan)
        self._a_f, self._b_f = forearm_fit_mm_per_v if forearm_fit_mm_per_v is not None else (math.nan, math.nan)
        self.tolerance_mm = float(tolerance_mm)
        self.upper_arm_mm = float(exo.upper_arm_mm)
        self.forearm_mm = float(exo.forearm_mm)
        self.changes = 0
        self.rejected = 0
        self.last_rejected_mm = (math.nan, math.nan)

    @classmethod
    def from_profile(cls, exo, profile, tolerance_mm: float = 0.5) -> "LiveArmLength":
        """Use the profile's stored rheostat fits (a missing fit means that segment takes lengths only)."""
        arm = profile.arm
        up = arm.upper_calibration
        fo = arm.forearm_calibration
        return cls(exo, None if up is None else (up.slope_mm_per_v, up.intercept_mm),
                   None if fo is None else (fo.slope_mm_per_v, fo.intercept_mm), tolerance_mm)

    def lengths_from_voltages(self, upper_v: float, forearm_v: float) -> tuple[float, float]:
        """(upper, forearm) lengths, mm, through the calibration lines (NaN where a fit is missing)."""
        return self._a_u * upper_v + self._b_u, self._a_f * forearm_v + self._b_f

    def update_from_voltages(self, upper_v: float, forearm_v: float) -> bool:
        """Per tick: rheostat voltages (V) -> lengths -> the model if changed beyond the tolerance."""
        return self.update_from_lengths_mm(self._a_u * upper_v + self._b_u, self._a_f * forearm_v + self._b_f)

    def update_from_lengths_m(self, lengths_m) -> bool:
        """Per tick, from ``MasterState.arm_lengths_m`` ((2,) array [upper, forearm], m; NaN where not sensed)."""
        upper_m, forearm_m = lengths_m.tolist()  # Python floats: numpy scalar arithmetic costs ~0.1 us a step
        return self.update_from_lengths_mm(upper_m * 1000.0, forearm_m * 1000.0)

    def update_from_lengths_mm(self, upper_mm: float, forearm_mm: float) -> bool:
        """Per tick: measured lengths, mm. Returns True when the model was updated."""
        if not (UPPER_ARM_RANGE_MM[0] <= upper_mm <= UPPER_ARM_RANGE_MM[1]
                and FOREARM_RANGE_MM[0] <= forearm_mm <= FOREARM_RANGE_MM[1]):  # NaN fails too
            self.rejected += 1
            self.last_rejected_mm = (upper_mm, forearm_mm)
            return False
        tol = self.tolerance_mm
        if abs(upper_mm - self.upper_arm_mm) <= tol and abs(forearm_mm - self.forearm_mm) <= tol:
            return False
        self.exo.set_arm_lengths_mm(upper_mm, forearm_mm)
        self.upper_arm_mm = upper_mm
        self.forearm_mm = forearm_mm
        self.changes += 1
        return True
