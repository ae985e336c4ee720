"""The compiled (numba) pass of :mod:`exoframe.safety.master_envelope`: the envelope over the joints.

:func:`envelope_pass` is :meth:`exoframe.safety.master_envelope.MasterEnvelope.apply`'s arithmetic (the
method's docstring and the module docstring of :mod:`exoframe.safety.master_envelope` give the rules): split
the request into the device's own compensation and the controller's addition, estimate the acceleration by a
least-squares line through the last ``N`` speeds, move the speed / acceleration weights toward their targets
at a bounded rate, cut the positive-work part of the addition and ramp in damping, clip the total.

``par`` (:data:`PAR_ROWS`, n) rows (named below): the torque bound (N m), the speed limit, its soft
threshold and 1 / (limit - soft) (rad/s), the same three for the acceleration (rad/s^2), the damping gain
(N m s/rad). ``state`` (:data:`STATE_ROWS`, n) rows, read and written: the acceleration estimate (rad/s^2),
the previous tick's speed (rad/s), the speed and the acceleration weights (0..1). ``hist`` (N, n): the last
``N`` speeds (rad/s), a ring whose newest row is ``ring[0]``; ``coef`` (N,): the fit's weights by age
(newest first), 1/s, so ``ddq = sum_k coef[k] * dq[t - k]``. ``rise_max`` / ``fall_max``: the largest rise /
fall of a weight per tick; ``inv_dt`` 1 / the tick period, 1/s (the one-tick speed change that flags a runaway,
:data:`RUNAWAY_FACTOR`).
"""

from __future__ import annotations

import math

import numba as nb

from exoframe._kernels.common import F1, F2, I1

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
DDQ_EST, DQ_PREV, W_V, W_A = 0, 1, 2, 3
STATE_ROWS = 4
#: entries of ``ring``: the newest row of ``hist``
RING_HEAD = 0
#: a one-tick speed change this many times the acceleration limit is no quantisation step and no operator's
#: hand (36 rad/s^2: one DM4340 step is 2.4 rad/s^2 at 500 Hz): a runaway or a blow, cut at once
RUNAWAY_FACTOR = 10.0


@nb.njit(nb.float64(nb.float64, nb.float64, nb.float64, nb.float64), cache=True, nogil=True)
def _toward(w, target, rise_max, fall_max):
    """``w`` moved toward ``target`` by at most ``rise_max`` up or ``fall_max`` down."""
    if target > w + rise_max:
        return w + rise_max
    if target < w - fall_max:
        return w - fall_max
    return target


@nb.njit(nb.int64(F1, F1, F1, F1, F1, F2, F2, F2, F1, I1, nb.boolean, nb.float64, nb.float64,
                  nb.float64), cache=True,
         nogil=True, boundscheck=False)
def envelope_pass(q, dq, tau_in, comp, tau_out, par, state, hist, coef, ring, primed, rise_max, fall_max,
                  inv_dt):
    """Enveloped ``tau_in`` into ``tau_out`` (may be the same array) around the compensation ``comp``;
    returns the status bits. A non-finite q or dq zeroes the output and returns NONFINITE_STATE (the
    estimator's state is untouched)."""
    n = q.shape[0]
    nh = hist.shape[0]
    chk = 0.0
    for i in range(n):
        chk += dq[i] + q[i]
    if chk - chk != 0.0:  # NaN/Inf anywhere (or absurd values > 1e307)
        for i in range(n):
            tau_out[i] = 0.0
        return NONFINITE_STATE
    head = ring[RING_HEAD] + 1
    if head >= nh:
        head = 0
    ring[RING_HEAD] = head
    status = 0
    for i in range(n):
        v = dq[i]
        g = comp[i]
        if not math.isfinite(g):
            g = 0.0
            status |= NONFINITE_TORQUE
        t = tau_in[i]
        if not math.isfinite(t):
            t = g  # a lost request keeps the compensation: the device's weight stays off the operator
            status |= NONFINITE_TORQUE
        m = par[TAU_MAX, i]
        if g > m:
            g = m
        elif g < -m:
            g = -m
        if t > m:  # clip the request first: the shaping below then works on bounded numbers
            t = m
            status |= TORQUE_CLIPPED
        elif t < -m:
            t = -m
            status |= TORQUE_CLIPPED
        t -= g  # the controller's addition beyond the compensation: the only part the limits shape
        # acceleration: least-squares slope of the last nh speeds (quantisation averages out)
        if primed:
            hist[head, i] = v
        else:
            for k in range(nh):
                hist[k, i] = v
        a = 0.0
        j = head
        for k in range(nh):
            a += coef[k] * hist[j, i]
            j -= 1
            if j < 0:
                j = nh - 1
        state[DDQ_EST, i] = a
        runaway = False
        if primed:
            a_step = (v - state[DQ_PREV, i]) * inv_dt
            if abs(a_step) > RUNAWAY_FACTOR * par[DDQ_MAX, i]:
                runaway = True
                a = a_step  # the fit would see it a window late
        state[DQ_PREV, i] = v
        # speed weight: ramp over the soft band, rate-limited, and whole at the limit
        av = abs(v)
        target = 0.0
        if av > par[DQ_SOFT, i]:
            target = min((av - par[DQ_SOFT, i]) * par[INV_DQ_BAND, i], 1.0)
        wv = _toward(state[W_V, i], target, rise_max, fall_max)
        if av >= par[DQ_MAX, i]:  # the paper's limit holds whatever the ramp's history
            wv = 1.0
            status |= SPEED_LIMIT
        state[W_V, i] = wv
        if t * v > 0.0:
            t *= 1.0 - wv
        # acceleration weight: the same ramp on |ddq|, rate-limited the same way
        aa = abs(a)
        target = 0.0
        if aa > par[DDQ_SOFT, i]:
            target = min((aa - par[DDQ_SOFT, i]) * par[INV_DDQ_BAND, i], 1.0)
            if aa > par[DDQ_MAX, i]:
                status |= ACCEL_LIMIT
        wa = _toward(state[W_A, i], target, rise_max, fall_max)
        if runaway:
            wa = 1.0
            status |= ACCEL_LIMIT
        state[W_A, i] = wa
        if t * a > 0.0:
            t *= 1.0 - wa
        w = wv if wv > wa else wa
        t += g - w * par[KD, i] * v
        if t > m:  # the damping may have pushed a joint past its bound
            t = m
        elif t < -m:
            t = -m
        tau_out[i] = t
    return status
