"""The master envelope's per-tick pass over the joints, compiled (numba).

:func:`envelope_pass` is :meth:`exoframe.safety.master_envelope.MasterEnvelope.apply`'s arithmetic (the
method's docstring and the module docstring of :mod:`exoframe.safety.master_envelope` give the rules):
clip to the torque bound, filter the finite-difference acceleration, cut the positive-work part above the
soft speed / acceleration thresholds and ramp in damping, clip again.

``par`` (8, n) rows: tau_max, dq_max, dq_soft, 1/(dq_max - dq_soft), ddq_max, ddq_soft,
1/(ddq_max - ddq_soft), kd. ``ddq`` and ``dq_prev`` (n,) are the filter state (read and written).
"""

from __future__ import annotations

import math

import numba as nb

from exoframe._kernels.common import F1, F2

#: status bits returned by the pass (and by :meth:`MasterEnvelope.apply`, which re-exports them)
OK = 0
TORQUE_CLIPPED = 1 << 0
SPEED_LIMIT = 1 << 1
ACCEL_LIMIT = 1 << 2
NONFINITE_TORQUE = 1 << 3
NONFINITE_STATE = 1 << 4


@nb.njit(nb.int64(F1, F1, F1, F1, F2, F1, F1, nb.boolean, nb.float64, nb.float64), cache=True,
         nogil=True, boundscheck=False)
def envelope_pass(q, dq, tau_in, tau_out, par, ddq, dq_prev, primed, alpha, inv_dt):
    """Enveloped ``tau_in`` into ``tau_out`` (may be the same array); returns the status bits.
    A non-finite q or dq zeroes the output and returns NONFINITE_STATE (the filter state is untouched)."""
    n = q.shape[0]
    chk = 0.0
    for i in range(n):
        chk += dq[i] + q[i]
    if chk - chk != 0.0:  # NaN/Inf anywhere (or absurd values > 1e307)
        for i in range(n):
            tau_out[i] = 0.0
        return NONFINITE_STATE
    status = 0
    for i in range(n):
        t = tau_in[i]
        v = dq[i]
        if not math.isfinite(t):
            t = 0.0
            status |= NONFINITE_TORQUE
        m = par[0, i]
        if t > m:  # clip first: the shaping below then works on bounded numbers
            t = m
            status |= TORQUE_CLIPPED
        elif t < -m:
            t = -m
            status |= TORQUE_CLIPPED
        a = ddq[i]
        if primed:  # filtered finite-difference acceleration
            a += alpha * ((v - dq_prev[i]) * inv_dt - a)
            ddq[i] = a
        dq_prev[i] = v
        # speed: cut the positive-work part, ramp in damping
        av = abs(v)
        w = 0.0
        if av > par[2, i]:
            w = min((av - par[2, i]) * par[3, i], 1.0)
            if av > par[1, i]:
                status |= SPEED_LIMIT
            if t * v > 0.0:
                t *= 1.0 - w
        # acceleration: cut the part pushing along ddq
        aa = abs(a)
        if aa > par[5, i]:
            wa = min((aa - par[5, i]) * par[6, i], 1.0)
            if aa > par[4, i]:
                status |= ACCEL_LIMIT
            if t * a > 0.0:
                t *= 1.0 - wa
            if wa > w:
                w = wa
        if w > 0.0:
            t -= w * par[7, i] * v
            if t > m:  # the damping may have pushed a joint past its bound
                t = m
            elif t < -m:
                t = -m
        tau_out[i] = t
    return status
