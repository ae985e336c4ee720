"""Jam (jamming) detector of the master joints.

Two conditions, each of which must persist for a set time before it becomes a fault (so a brief stiction or a
single bad sample does not stop a session):

* **Stall**: the commanded torque is high (``|tau_cmd| >= torque_fraction * tau_max``) while the joint does not
  move (``|dq| < still_speed``) and its tracking error is large (``|q_d - q| >= tracking_error``) and not
  shrinking, for ``stall_time_s``.
* **Torque mismatch** (devices with torque sensing): ``|tau_measured - tau_model| >= mismatch_fraction *
  tau_max`` for ``mismatch_time_s``, ``tau_model`` being what the model predicts the joint needs (e.g. the
  commanded torque, or the gravity torque at rest).

:meth:`JamDetector.update` returns 0, :data:`STALL` or :data:`MISMATCH`; ``joint`` names the joint. The
per-joint pass is compiled (:mod:`exoframe.safety.jam_timers`); no allocation.
"""

from __future__ import annotations

import math

import numpy as np

from exoframe._kernels.common import entry, float64_shaped
from exoframe.safety.jam_timers import MISMATCH, OK, STALL, jam_timers  # noqa: F401 - the codes, re-exported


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
        self._par = np.vstack([config.torque_fraction * t, config.mismatch_fraction * t])
        self._sc = np.array([math.radians(config.still_speed_deg_s), math.radians(config.tracking_error_deg),
                             config.stall_time_s, config.mismatch_time_s])
        self.stall_time_s = config.stall_time_s
        self.mismatch_time_s = config.mismatch_time_s
        self._timers = np.full((3, self.n), math.nan)
        self._timers[1] = 0.0
        self._where = np.zeros(1, dtype=np.int64)
        self._none = np.zeros(self.n)
        self._update = entry(jam_timers)  # update() checks the arrays it is given
        self.joint = -1

    def reset(self) -> None:
        """Clear the timers (after a re-engage)."""
        self._timers[0] = math.nan
        self._timers[2] = math.nan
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
        code = self._update(t_s, q_rad, dq_rad_s, q_d_rad, none if tau_cmd_nm is None else tau_cmd_nm,
                            tau_cmd_nm is not None, tau_measured_nm if mis else none,
                            tau_model_nm if mis else none, mis, self._par, self._sc, self._timers, self._where)
        if code:
            self.joint = int(self._where[0])
        return code
