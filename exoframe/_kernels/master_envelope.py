"""The compiled (numba) pass of :mod:`exoframe.safety.master_envelope`: the envelope over the joints.

:func:`envelope_pass` is :meth:`exoframe.safety.master_envelope.MasterEnvelope.apply`'s arithmetic (the
method's docstring and the module docstring of :mod:`exoframe.safety.master_envelope` give the rules):
clip to the torque bound, filter the finite-difference acceleration, cut the positive-work part above the
soft speed / acceleration thresholds and ramp in damping, clip again.

``par`` (:data:`PAR_ROWS`, n) rows (named below): the torque bound (N m), the speed limit, its soft
threshold and 1 / (limit - soft) (rad/s), the same three for the acceleration (rad/s^2), the damping gain
(N m s/rad). ``state`` (:data:`STATE_ROWS`, n) rows, read and written: the filtered acceleration estimate
(rad/s^2) and the previous tick's speed (rad/s).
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

#: rows of ``par``
TAU_MAX, DQ_MAX, DQ_SOFT, INV_DQ_BAND, DDQ_MAX, DDQ_SOFT, INV_DDQ_BAND, KD = range(8)
PAR_ROWS = 8
#: rows of ``state``
DDQ_EST, DQ_PREV = 0, 1
STATE_ROWS = 2


@nb.njit(nb.int64(F1, F1, F1, F1, F2, F2, nb.boolean, nb.float64, nb.float64), cache=True,
         nogil=True, boundscheck=False)
def envelope_pass(q, dq, tau_in, tau_out, par, state, primed, alpha, inv_dt):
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
        m = par[TAU_MAX, i]
        if t > m:  # clip first: the shaping below then works on bounded numbers
            t = m
            status |= TORQUE_CLIPPED
        elif t < -m:
            t = -m
            status |= TORQUE_CLIPPED
        a = state[DDQ_EST, i]
        if primed:  # filtered finite-difference acceleration
            a += alpha * ((v - state[DQ_PREV, i]) * inv_dt - a)
            state[DDQ_EST, i] = a
        state[DQ_PREV, i] = v
        # speed: cut the positive-work part, ramp in damping
        av = abs(v)
        w = 0.0
        if av > par[DQ_SOFT, i]:
            w = min((av - par[DQ_SOFT, i]) * par[INV_DQ_BAND, i], 1.0)
            if av > par[DQ_MAX, i]:
                status |= SPEED_LIMIT
            if t * v > 0.0:
                t *= 1.0 - w
        # acceleration: cut the part pushing along ddq
        aa = abs(a)
        if aa > par[DDQ_SOFT, i]:
            wa = min((aa - par[DDQ_SOFT, i]) * par[INV_DDQ_BAND, i], 1.0)
            if aa > par[DDQ_MAX, i]:
                status |= ACCEL_LIMIT
            if t * a > 0.0:
                t *= 1.0 - wa
            if wa > w:
                w = wa
        if w > 0.0:
            t -= w * par[KD, i] * v
            if t > m:  # the damping may have pushed a joint past its bound
                t = m
            elif t < -m:
                t = -m
        tau_out[i] = t
    return status
