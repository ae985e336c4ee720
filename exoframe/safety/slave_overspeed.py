"""Slave joint overspeed: the measured joint speed against the robot's own limit (``SlaveRobot.dq_max_rad_s``).

The motion filter keeps the *commanded* speed within the limit; a measured speed above it by more than
:data:`OVERSPEED_MARGIN` means the robot is being driven by something else (an ejection from a penetrating
start, a collision impulse, a controller fault). The station faults ``slave_overspeed`` on the first tick it
sees one (detection within one tick, 2 ms at 500 Hz) and holds.
"""

from __future__ import annotations

import numpy as np

#: how far above the robot's joint speed limit a measured speed must be to fault: 20 % (the Panda's own
#: controller reflex trips on the limit itself, libfranka's ``joint_velocity_violation``; the margin leaves room
#: for the impedance controller's overshoot in a tick, which the motion filter does not see)
OVERSPEED_MARGIN = 0.2


class SlaveOverspeed:
    """``check(dq)`` -> the first joint whose |measured speed| exceeds ``(1 + margin) dq_max`` (rad/s), or -1."""

    def __init__(self, dq_max_rad_s, margin: float = OVERSPEED_MARGIN) -> None:
        lim = np.asarray(dq_max_rad_s, dtype=float) * (1.0 + float(margin))
        if not (np.all(np.isfinite(lim)) and np.all(lim > 0)):
            raise ValueError(f"joint speed limits must be finite and > 0 rad/s, got {dq_max_rad_s!r}")
        self.limit_rad_s = lim
        self._lim = lim.tolist()
        self.margin = float(margin)

    def check(self, dq_rad_s) -> int:
        """The first overspeeding joint's index, or -1 (a NaN speed is the reading check's business)."""
        for j, (v, lim) in enumerate(zip(dq_rad_s.tolist(), self._lim)):
            if v > lim or v < -lim:
                return j
        return -1
