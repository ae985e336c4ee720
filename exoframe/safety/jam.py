"""Jam (jamming) detector of the master joints.

Two conditions, each of which must persist for a set time before it becomes a fault (so a brief stiction or a
single bad sample does not stop a session):

* **Stall**: the commanded torque is high (``|tau_cmd| >= torque_fraction * tau_max``) while the joint does not
  move (``|dq| < still_speed``) and its tracking error is large (``|q_d - q| >= tracking_error``) and not
  shrinking, for ``stall_time_s``.
* **Torque mismatch** (devices with torque sensing): ``|tau_measured - tau_model| >= mismatch_fraction *
  tau_max`` for ``mismatch_time_s``, ``tau_model`` being what the model predicts the joint needs (e.g. the
  commanded torque, or the gravity torque at rest).

:meth:`JamDetector.update` returns 0, :data:`STALL` or :data:`MISMATCH`; ``joint`` names the joint. Scalar loop,
no allocation.
"""

from __future__ import annotations

import math

import numpy as np

OK = 0
STALL = 1
MISMATCH = 2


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
        self._tau_hi = (config.torque_fraction * t).tolist()
        self._mis = (config.mismatch_fraction * t).tolist()
        self._still = math.radians(config.still_speed_deg_s)
        self._err = math.radians(config.tracking_error_deg)
        self.stall_time_s = config.stall_time_s
        self.mismatch_time_s = config.mismatch_time_s
        self._stall_since = [math.nan] * self.n
        self._stall_err0 = [0.0] * self.n
        self._mis_since = [math.nan] * self.n
        self.joint = -1

    def reset(self) -> None:
        """Clear the timers (after a re-engage)."""
        for i in range(self.n):
            self._stall_since[i] = math.nan
            self._mis_since[i] = math.nan
        self.joint = -1

    def update(self, t_s: float, q_rad, dq_rad_s, q_d_rad, tau_cmd_nm, tau_measured_nm=None,
               tau_model_nm=None) -> int:
        """Advance the timers at time ``t_s``; return ``STALL``/``MISMATCH`` (and set ``joint``) or 0.

        ``tau_cmd_nm`` None means the commanded torque is unknown (position-controlled joints): then a joint
        that does not move while its tracking error stays large counts as stalled.
        """
        q = q_rad.tolist()
        dq = dq_rad_s.tolist()
        qd = q_d_rad.tolist()
        tau = tau_cmd_nm.tolist() if tau_cmd_nm is not None else None
        ss, e0 = self._stall_since, self._stall_err0
        for i in range(self.n):
            err = abs(qd[i] - q[i])
            # torque unknown (a position-controlled slave): the stall test rests on motion and error alone
            high = tau is None or abs(tau[i]) >= self._tau_hi[i]
            if high and abs(dq[i]) < self._still and err >= self._err:
                if ss[i] != ss[i]:  # NaN: condition starts now
                    ss[i] = t_s
                    e0[i] = err
                elif err < e0[i] - self._err:  # error shrinking: the joint is getting there after all
                    ss[i] = t_s
                    e0[i] = err
                elif t_s - ss[i] >= self.stall_time_s:
                    self.joint = i
                    return STALL
            else:
                ss[i] = math.nan
        if tau_measured_nm is not None and tau_model_nm is not None:
            tm = tau_measured_nm.tolist()
            tp = tau_model_nm.tolist()
            ms = self._mis_since
            for i in range(self.n):
                d = tm[i] - tp[i]
                if d == d and abs(d) >= self._mis[i]:  # NaN (not sensed) never counts
                    if ms[i] != ms[i]:
                        ms[i] = t_s
                    elif t_s - ms[i] >= self.mismatch_time_s:
                        self.joint = i
                        return MISMATCH
                else:
                    ms[i] = math.nan
        return OK
