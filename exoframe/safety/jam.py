"""Jam (jamming) detector of the master joints.

Two conditions, each of which must persist for a set time before it becomes a fault (so a brief stiction or a
single bad sample does not stop a session):

* **Stall**: the commanded torque is high (``|tau_cmd| >= torque_fraction * tau_max``) while the joint does not
  move (``|dq| < still_speed``) and its tracking error is large (``|q_d - q| >= tracking_error``) and not
  shrinking, for ``stall_time_s``.
* **Torque mismatch** (devices with torque sensing): ``|tau_measured - tau_model| >= mismatch_fraction *
  tau_max`` for ``mismatch_time_s``, ``tau_model`` being what the model predicts the joint needs (e.g. the
  commanded torque, or the gravity torque at rest);
* **Torque into a still joint** (the same residual, while ``|dq| < still_speed``) for
  :data:`STILL_MISMATCH_TIME_S` (10 ms): the measured torque departs from the model by 30 % of the bound and
  moves nothing, which is what a jammed gear does. The threshold is set against the torque reading's noise
  (:data:`TORQUE_NOISE_FRACTION`: 0.3 of the bound is 15 sigma, so noise alone never crosses it; five
  consecutive 500 Hz readings must); the short persistence rejects only what is shorter still: one corrupt
  reply, a current loop settling after a torque step (< 2 ms on these drives). The longer timer remains
  for a moving joint, where a large residual can be the wearer's own push on the link.

:meth:`JamDetector.update` returns 0, :data:`STALL` or :data:`MISMATCH`; ``joint`` names the joint. The
per-joint pass is compiled (:mod:`exoframe._kernels.jam`); no allocation.
"""

from __future__ import annotations

import math

import numpy as np

from exoframe._kernels.common import entry, float64_shaped
from exoframe._kernels.jam import (  # noqa: F401 - the codes, re-exported
    HAS_MISMATCH,
    HAS_TAU_CMD,
    JOINT_ROWS,
    MISMATCH,
    MISMATCH_NM,
    MISMATCH_START,
    MISMATCH_TIME,
    OK,
    SC_SIZE,
    STALL,
    STALL_ERROR,
    STALL_START,
    STALL_TIME,
    STILL_MISMATCH_START,
    STILL_MISMATCH_TIME,
    STILL_SPEED,
    TORQUE_HIGH,
    TRACKING_ERROR,
    jam_timers,
)

#: how long the torque residual must hold on a joint that does not move before it is a jam, s (module docstring)
STILL_MISMATCH_TIME_S = 0.01
#: the torque reading's noise the thresholds are set against, fraction of the joint's torque bound, 1 sigma (a
#: 12-bit torque reply quantises to 0.05 % of the motor's range; current sensing adds ~1 %; 2 % is the margin)
TORQUE_NOISE_FRACTION = 0.02


class JamDetector:
    """Per-joint stall / torque-mismatch timers.

    Args:
        tau_max_nm: the envelope's torque bound (n,), N m (thresholds are fractions of it); for a slave
            without torque information pass ones and call ``update`` with ``tau_cmd_nm=None``.
        config: a :class:`~exoframe.safety.config.JamSafety`.
    """

    def __init__(self, tau_max_nm, config) -> None:
        t = np.asarray(tau_max_nm, dtype=float)
        self.n = t.shape[0]
        self._shape = (self.n,)
        # the per-joint table of the compiled pass: thresholds (N m) and timers (NaN: idle)
        self._joints = np.full((JOINT_ROWS, self.n), math.nan)
        self._joints[TORQUE_HIGH] = config.torque_fraction * t
        self._joints[MISMATCH_NM] = config.mismatch_fraction * t
        self._joints[STALL_ERROR] = 0.0
        self._sc = np.zeros(SC_SIZE)
        self._sc[STILL_SPEED] = math.radians(config.still_speed_deg_s)
        self._sc[TRACKING_ERROR] = math.radians(config.tracking_error_deg)
        self._sc[STALL_TIME], self._sc[MISMATCH_TIME] = config.stall_time_s, config.mismatch_time_s
        self._sc[STILL_MISMATCH_TIME] = min(STILL_MISMATCH_TIME_S, config.mismatch_time_s)
        self.stall_time_s = config.stall_time_s
        self.mismatch_time_s = config.mismatch_time_s
        self._where = np.zeros(1, dtype=np.int64)
        self._none = np.zeros(self.n)
        self._update = entry(jam_timers)  # update() checks the arrays it is given
        self.joint = -1

    def reset(self) -> None:
        """Clear the timers (after a re-engage)."""
        self._joints[STALL_START] = math.nan
        self._joints[MISMATCH_START] = math.nan
        self._joints[STILL_MISMATCH_START] = math.nan
        self.joint = -1

    def update(self, t_s: float, q_rad, dq_rad_s, q_d_rad, tau_cmd_nm, tau_measured_nm=None,
               tau_model_nm=None) -> int:
        """Advance the timers at time ``t_s``; return ``STALL``/``MISMATCH`` (and set ``joint``) or 0.

        ``tau_cmd_nm`` None means the commanded torque is unknown (position-controlled joints): then a joint
        that does not move while its tracking error stays large counts as stalled.
        """
        none = self._none
        mis = tau_measured_nm is not None and tau_model_nm is not None
        if not (float64_shaped(self._shape, q_rad, dq_rad_s, q_d_rad, none if tau_cmd_nm is None else tau_cmd_nm)
                and (not mis or float64_shaped(self._shape, tau_measured_nm, tau_model_nm))):
            raise TypeError(f"JamDetector.update takes float64 numpy arrays of shape {self._shape} (or None for "
                            f"the optional torques)")
        if tau_cmd_nm is None:
            tau_cmd_nm, inputs = none, 0
        else:
            inputs = HAS_TAU_CMD
        if mis:
            inputs |= HAS_MISMATCH
        else:
            tau_measured_nm = tau_model_nm = none
        code = self._update(t_s, q_rad, dq_rad_s, q_d_rad, tau_cmd_nm, tau_measured_nm, tau_model_nm, inputs,
                            self._joints, self._sc, self._where)
        if code:
            self.joint = int(self._where[0])
        return code
