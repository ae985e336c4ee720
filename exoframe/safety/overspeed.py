"""The operator's measured joint speed, watched: ``master_overspeed`` when the shaping did not hold.

The envelope (:mod:`exoframe.safety.master_envelope`) shapes the torque so that the controller adds no energy
at and above the speed limit; that shaping assumes the model it was given. This watch does not: it compares the
measured speed of every joint with the limit and trips when

* the speed has been above the limit for a net :data:`OVER_LIMIT_TIME_S` (10 ms: five readings at 500 Hz; a
  leaky count, +1 per reading above, -1 per reading below): the envelope damps a joint at the limit, so a joint
  that stays over it is being driven by something the envelope does not see; or
* the speed is above :data:`MARGIN` (1.25) times the limit on two readings in a row, or on two of three (a
  leaky count, +3 per reading above, -1 per reading below, trips at 4): far past the limit, one reading is
  enough to believe it except that a single corrupt reply must not stop a session, and the drivers give no
  filtered speed of their own (the DM and RS motors report the speed their encoders differentiate, one reply
  per tick), so the filter is the confirmation by the next readings. A joint chattering at an end stop under a
  runaway torque (above, below, above) is caught by it, which a count of readings in a row would miss.

The station then goes to its safe state (zero feed-forward: the strategy's torque is dropped; damping, plus
gravity compensation so the device's weight stays off the arm). :meth:`OverspeedWatch.check` allocates nothing.
"""

from __future__ import annotations

import math

import numpy as np

from exoframe._kernels.common import entry, float64_shaped
from exoframe._kernels.overspeed import LIMIT, PAR_ROWS, overspeed_pass
from exoframe._kernels.overspeed import MARGIN as MARGIN_ROW

#: the margin over the speed limit past which two readings trip the watch
MARGIN = 1.25
#: the margin's leaky count: + MARGIN_UP per reading above, -1 per reading below, trips at MARGIN_TRIP
MARGIN_UP = 3
MARGIN_TRIP = 4
#: how long a joint may stay above the limit itself, s
OVER_LIMIT_TIME_S = 0.010


class OverspeedWatch:
    """Per-joint watch of the measured speed against ``dq_max_rad_s`` (n,), rad/s, at tick period ``dt_s``."""

    def __init__(self, dq_max_rad_s, dt_s: float, margin: float = MARGIN,
                 over_limit_time_s: float = OVER_LIMIT_TIME_S) -> None:
        lim = np.asarray(dq_max_rad_s, dtype=float)
        if lim.ndim != 1 or not np.all(np.isfinite(lim)) or not np.all(lim > 0):
            raise ValueError(f"speed limits must be finite and > 0 rad/s, got {lim.tolist()}")
        if not (dt_s > 0 and math.isfinite(dt_s) and margin >= 1.0 and over_limit_time_s > 0):
            raise ValueError("dt_s > 0, margin >= 1 and over_limit_time_s > 0 are required")
        self.n = lim.shape[0]
        self._shape = (self.n,)
        self.margin = float(margin)
        self.dq_max_rad_s = lim
        self._par = np.zeros((PAR_ROWS, self.n))
        self._par[LIMIT] = lim
        self._par[MARGIN_ROW] = margin * lim
        #: readings above the limit that trip it (10 ms: 5 at 500 Hz, at least 1)
        self.over_readings = max(1, int(math.ceil(over_limit_time_s / dt_s - 1e-9)))
        self._count = np.zeros((2, self.n), dtype=np.int64)
        self._pass = entry(overspeed_pass)
        self.joint = -1

    def reset(self) -> None:
        """Clear the counters (a re-enable)."""
        self._count[:] = 0
        self.joint = -1

    def check(self, dq_rad_s: np.ndarray) -> int:
        """Count one accepted reading (n,), rad/s; the tripped joint + 1 (also in :attr:`joint`), or 0."""
        if not float64_shaped(self._shape, dq_rad_s):
            raise TypeError(f"OverspeedWatch.check takes a float64 array of shape {self._shape}")
        hit = self._pass(dq_rad_s, self._par, self._count, self.over_readings, MARGIN_UP, MARGIN_TRIP)
        if hit:
            self.joint = hit - 1
        return hit

    def check_record(self, dq_rad_s: np.ndarray) -> int:
        """:meth:`check` for the station's own reading array (float64 (n,), allocated by the framework and
        never replaced: :func:`~exoframe._kernels.common.entry`'s rule), without the per-call dtype check."""
        hit = self._pass(dq_rad_s, self._par, self._count, self.over_readings, MARGIN_UP, MARGIN_TRIP)
        if hit:
            self.joint = hit - 1
        return hit

    def describe(self, dq_rad_s: np.ndarray, joint_names=None) -> str:
        """The fault message for the tripped joint: its speed, the limit, the rule that tripped."""
        j = self.joint
        name = joint_names[j] if joint_names is not None else f"joint {j}"
        lim = self.dq_max_rad_s[j]
        return (f"exoskeleton joint {name} at {math.degrees(abs(float(dq_rad_s[j]))):.0f} deg/s, limit "
                f"{math.degrees(lim):.0f} deg/s: above the limit for a net {self.over_readings} readings, or above "
                f"{self.margin:g}x it on 2 of 3")
