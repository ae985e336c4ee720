"""Slave target shaping (placeholder core: a per-joint velocity/acceleration/position limiter).

Replaced below by the QP safety filter + Ruckig; the public API (reset / apply) stays.
"""

from __future__ import annotations

import numpy as np

OK = 0
VEL_LIMITED = 1 << 0
ACC_LIMITED = 1 << 1
POS_LIMITED = 1 << 2
NONFINITE_REQUEST = 1 << 3


class SlaveMotionFilter:
    """Shapes the mapping's joint request into a target the robot may follow.

    Args:
        n_dof: number of joints.
        q_min, q_max: joint position limits (n,), rad.
        dq_max, ddq_max, dddq_max: velocity (rad/s), acceleration (rad/s^2), jerk (rad/s^3) limits (n,).
        dt_s: tick period, s.
    """

    def __init__(self, n_dof, q_min, q_max, dq_max, ddq_max, dddq_max, dt_s, **_ignored) -> None:
        self.n = int(n_dof)
        self.q_min = np.asarray(q_min, float).copy()
        self.q_max = np.asarray(q_max, float).copy()
        self.dq_max = np.broadcast_to(np.asarray(dq_max, float), (self.n,)).copy()
        self.ddq_max = np.broadcast_to(np.asarray(ddq_max, float), (self.n,)).copy()
        self.dddq_max = np.broadcast_to(np.asarray(dddq_max, float), (self.n,)).copy()
        self.dt_s = float(dt_s)
        self.q = np.zeros(self.n)
        self.dq = np.zeros(self.n)
        self._v = np.zeros(self.n)

    def reset(self, q_now) -> None:
        """Start from rest at ``q_now``."""
        self.q[:] = q_now
        self.dq[:] = 0.0

    def apply(self, q_request, q_out, dq_out) -> int:
        """Fill ``q_out``/``dq_out`` with the next limited target toward ``q_request``; return a status."""
        status = 0
        v = self._v
        if not np.all(np.isfinite(q_request)):
            v[:] = 0.0
            status |= NONFINITE_REQUEST
        else:
            np.clip(q_request, self.q_min, self.q_max, out=v)
            v -= self.q
            v /= self.dt_s
        np.clip(v, -self.dq_max, self.dq_max, out=v)
        lo = self.dq - self.ddq_max * self.dt_s
        hi = self.dq + self.ddq_max * self.dt_s
        np.clip(v, lo, hi, out=v)
        self.dq[:] = v
        self.q += v * self.dt_s
        q_out[:] = self.q
        dq_out[:] = self.dq
        return status
