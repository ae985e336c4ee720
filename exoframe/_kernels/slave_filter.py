"""The compiled (numba) pass of :mod:`exoframe.safety.slave_filter`: request, bounds, Cartesian checks.

:func:`plan_velocity` does steps 1 and the no-QP part of step 2 of :mod:`exoframe.safety.slave_filter`
for all joints at once. In plain Python the same work was a scalar loop plus two dozen small numpy calls,
each costing about 1-2 us of interpreter and dispatch overhead on a small machine; compiled, the whole pass
is well under a microsecond plus one call's dispatch. The maths is unchanged (the filter's tests check it).

Array layouts (all float64, written in place where marked; the row and entry names are module constants,
compile-time constants to numba):

* ``x`` (3, n): rows ``Q_CMD``, ``DQ_CMD``, ``DDQ_CMD`` -- the shaped state at the start of the tick.
* ``par`` (:data:`PAR_ROWS`, n): rows ``Q_MIN``, ``Q_MAX`` (rad), ``DQ_MAX`` (rad/s), ``TWO_AB`` 2 a_b
  (rad/s^2), ``JERK_RAMP`` a/j (s), ``K_JERK`` the jerk-stop gain, ``INV_2J`` 1/(2 j).
* ``w`` (4, n), written: rows ``R_PREV`` (previous clipped request), ``V`` (request, then its filtered
  value), ``UB``, ``LB`` (per-joint velocity bounds, rad/s).
* ``J`` (3, n), ``p`` (3,): end-effector positional Jacobian and position (base frame).
* ``box`` (4, 3): rows ``BOX_MIN``, ``BOX_MAX`` (the workspace, m) and, written, ``BARRIER_HI``,
  ``BARRIER_LO`` (the barrier bounds on J v, m/s).
* ``sc`` (:data:`SC_SIZE`,): ``INV_DT`` 1/dt (1/s), ``C_NOMINAL`` margin x Cartesian speed limit (m/s),
  ``BARRIER_GAIN`` (1/s), ``RETURN_SPEED`` the cap for moving back in from outside the box (m/s), and,
  written, ``C_CAP`` the Cartesian speed cap used this tick (m/s).
* ``flags``: ``HAVE_PREV`` (a previous request exists, else the feed-forward is 0), ``CARTESIAN``
  (Cartesian constraints are on), ``HAS_BOX`` (a workspace box is set).

The return value is the filter's status bits plus :data:`NEED_QP` when the clipped request breaks a bound.
"""

from __future__ import annotations

import math

import numba as nb

from exoframe._kernels.common import F1, F2

#: status bits of the filter (:mod:`exoframe.safety.slave_filter` re-exports them)
OK = 0
VEL_LIMITED = 1 << 0  # a constraint changed the request
EE_SPEED_LIMITED = 1 << 1
POS_LIMITED = 1 << 2
WORKSPACE_LIMITED = 1 << 3
NONFINITE_REQUEST = 1 << 4
#: status bit (not reported): the QP has to be solved this tick
NEED_QP = 1 << 8

#: rows of ``x``
Q_CMD, DQ_CMD, DDQ_CMD = 0, 1, 2
#: rows of ``par``
Q_MIN, Q_MAX, DQ_MAX, TWO_AB, JERK_RAMP, K_JERK, INV_2J = range(7)
PAR_ROWS = 7
#: rows of ``w``
R_PREV, V, UB, LB = range(4)
W_ROWS = 4
#: rows of ``box``
BOX_MIN, BOX_MAX, BARRIER_HI, BARRIER_LO = range(4)
BOX_ROWS = 4
#: entries of ``sc``
INV_DT, C_NOMINAL, BARRIER_GAIN, RETURN_SPEED, C_CAP = range(5)
SC_SIZE = 5
#: bits of ``flags``
HAVE_PREV, CARTESIAN, HAS_BOX = 1, 2, 4


@nb.njit(nb.int64(F1, F2, F2, F2, F2, F1, F2, F1, nb.int64), cache=True, nogil=True, boundscheck=False)
def plan_velocity(q_req, x, par, w, J, p, box, sc, flags):
    """One tick's velocity request, bounds and constraint checks (see the module docstring for layouts).
    A non-finite request brakes (v = 0)."""
    have_prev = (flags & HAVE_PREV) != 0
    inv_dt = sc[INV_DT]
    n = x.shape[1]
    status = 0
    finite = True
    for i in range(n):
        if not math.isfinite(q_req[i]):
            finite = False
    if not finite:
        status |= NONFINITE_REQUEST
    breaks = False
    for i in range(n):
        xq = x[Q_CMD, i]
        vm = par[DQ_MAX, i]
        ab2 = par[TWO_AB, i]
        # braking-aware position bounds
        ramp = abs(x[DQ_CMD, i]) * par[JERK_RAMP, i]
        d = par[Q_MAX, i] - xq - ramp
        hi = math.sqrt(ab2 * d) if d > 0.0 else 0.0
        if hi > vm:
            hi = vm
        d = xq - par[Q_MIN, i] - ramp
        lo = math.sqrt(ab2 * d) if d > 0.0 else 0.0
        lo = -lo if lo < vm else -vm
        w[UB, i] = hi
        w[LB, i] = lo
        if finite:
            r = q_req[i]
            if r < par[Q_MIN, i]:
                r = par[Q_MIN, i]
            elif r > par[Q_MAX, i]:
                r = par[Q_MAX, i]
            if have_prev:
                ff = (r - w[R_PREV, i]) * inv_dt
                if ff > vm:
                    ff = vm
                elif ff < -vm:
                    ff = -vm
                e = w[R_PREV, i] - xq
            else:
                ff = 0.0
                e = r - xq
            w[R_PREV, i] = r
            ae = abs(e)
            lim = math.sqrt(ab2 * ae)
            lj = (par[K_JERK, i] * ae * ae) ** (1.0 / 3.0)
            if lj < lim:
                lim = lj
            c = e * inv_dt
            if c > lim:
                c = lim
            elif c < -lim:
                c = -lim
            vi = ff + c
        else:
            vi = 0.0
        w[V, i] = vi
        if vi > hi or vi < lo:
            breaks = True
    if not flags & CARTESIAN:
        for i in range(n):
            if w[V, i] > w[UB, i]:
                w[V, i] = w[UB, i]
            elif w[V, i] < w[LB, i]:
                w[V, i] = w[LB, i]
        return status
    # the most speed Ruckig's unwinding of the current accelerations can add: ||J||_F ||ddq^2 / 2j||
    jf2 = 0.0
    t2 = 0.0
    for i in range(n):
        t = x[DDQ_CMD, i] * x[DDQ_CMD, i] * par[INV_2J, i]
        t2 += t * t
        for k in range(3):
            jf2 += J[k, i] * J[k, i]
    c = sc[C_NOMINAL] - math.sqrt(jf2 * t2)
    if c < 0.0:
        c = 0.0
    sc[C_CAP] = c
    # the operator's direction, scaled onto the sphere
    s2 = 0.0
    for k in range(3):
        jv = 0.0
        for i in range(n):
            jv += J[k, i] * w[V, i]
        s2 += jv * jv
    s = math.sqrt(s2)
    if s > c:
        f = c / s
        need = False
        for i in range(n):
            w[V, i] *= f
            if w[V, i] > w[UB, i] or w[V, i] < w[LB, i]:
                need = True
        status |= EE_SPEED_LIMITED
    else:
        need = breaks
    if need:
        status |= VEL_LIMITED | POS_LIMITED
    if flags & HAS_BOX:
        gain, half = sc[BARRIER_GAIN], sc[RETURN_SPEED]
        hit = False
        for k in range(3):
            hi = gain * (box[BOX_MAX, k] - p[k])
            if hi < -half:
                hi = -half  # from outside: back in at <= half the limit
            lo = gain * (box[BOX_MIN, k] - p[k])
            if lo > half:
                lo = half
            box[BARRIER_HI, k] = hi
            box[BARRIER_LO, k] = lo
            jv = 0.0
            for i in range(n):
                jv += J[k, i] * w[V, i]
            if jv > hi or jv < lo:
                hit = True
        if hit:
            need = True
            status |= WORKSPACE_LIMITED
    if need:
        status |= NEED_QP
    return status
