"""The slave filter's per-tick arithmetic as one compiled pass (numba): request, bounds, Cartesian checks.

:func:`plan_velocity` does steps 1 and the no-QP part of step 2 of :mod:`exoframe.safety.slave_filter`
for all joints at once. In plain Python the same work was a scalar loop plus two dozen small numpy calls,
each costing about 1-2 us of interpreter and dispatch overhead on a small machine; compiled, the whole pass
is well under a microsecond plus one call's dispatch. The maths is unchanged (the filter's tests check it).

Array layouts (all float64, written in place where marked):

* ``x`` (3, n): rows q_cmd, dq_cmd, ddq_cmd -- the shaped state at the start of the tick.
* ``par`` (7, n): rows q_min, q_max, dq_max, 2 a_b, a/j (jerk ramp time), k_j (jerk-stop gain), 1/(2 j).
* ``w`` (4, n), written: rows r_prev (previous clipped request), v (request, then its filtered value),
  ub, lb (per-joint velocity bounds).
* ``J`` (3, n), ``p`` (3,): end-effector positional Jacobian and position (base frame).
* ``box`` (2, 3): workspace min and max rows; ``wb`` (2, 3), written: barrier bounds on (J v) hi, lo.
* ``out`` (1,), written: the Cartesian speed cap c used this tick, m/s.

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

_SIG = nb.int64(F1, F2, F2, F2, F2, F1, F2, F2, F1, nb.boolean, nb.float64, nb.float64, nb.float64,
                nb.float64, nb.boolean, nb.boolean)


@nb.njit(_SIG, cache=True, nogil=True, boundscheck=False)
def plan_velocity(q_req, x, par, w, J, p, box, wb, out, have_prev, inv_dt, c_nominal, gain, half,
                  cartesian, has_box):
    """One tick's velocity request, bounds and constraint checks (see the module docstring for layouts).

    ``have_prev``: a previous request exists (else the feed-forward is 0); ``inv_dt``: 1/dt, 1/s;
    ``c_nominal``: margin x Cartesian speed limit, m/s; ``gain``, ``half``: workspace barrier gain (1/s) and
    the speed cap for moving back in from outside (m/s). A non-finite request brakes (v = 0).
    """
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
        xq = x[0, i]
        vm = par[2, i]
        ab2 = par[3, i]
        # braking-aware position bounds
        ramp = abs(x[1, i]) * par[4, i]
        d = par[1, i] - xq - ramp
        hi = math.sqrt(ab2 * d) if d > 0.0 else 0.0
        if hi > vm:
            hi = vm
        d = xq - par[0, i] - ramp
        lo = math.sqrt(ab2 * d) if d > 0.0 else 0.0
        lo = -lo if lo < vm else -vm
        w[2, i] = hi
        w[3, i] = lo
        if finite:
            r = q_req[i]
            if r < par[0, i]:
                r = par[0, i]
            elif r > par[1, i]:
                r = par[1, i]
            if have_prev:
                ff = (r - w[0, i]) * inv_dt
                if ff > vm:
                    ff = vm
                elif ff < -vm:
                    ff = -vm
                e = w[0, i] - xq
            else:
                ff = 0.0
                e = r - xq
            w[0, i] = r
            ae = abs(e)
            lim = math.sqrt(ab2 * ae)
            lj = (par[5, i] * ae * ae) ** (1.0 / 3.0)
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
        w[1, i] = vi
        if vi > hi or vi < lo:
            breaks = True
    if not cartesian:
        for i in range(n):
            if w[1, i] > w[2, i]:
                w[1, i] = w[2, i]
            elif w[1, i] < w[3, i]:
                w[1, i] = w[3, i]
        return status
    # the most speed Ruckig's unwinding of the current accelerations can add: ||J||_F ||ddq^2 / 2j||
    jf2 = 0.0
    t2 = 0.0
    for i in range(n):
        t = x[2, i] * x[2, i] * par[6, i]
        t2 += t * t
        for k in range(3):
            jf2 += J[k, i] * J[k, i]
    c = c_nominal - math.sqrt(jf2 * t2)
    if c < 0.0:
        c = 0.0
    out[0] = c
    # the operator's direction, scaled onto the sphere
    s2 = 0.0
    for k in range(3):
        jv = 0.0
        for i in range(n):
            jv += J[k, i] * w[1, i]
        s2 += jv * jv
    s = math.sqrt(s2)
    if s > c:
        f = c / s
        need = False
        for i in range(n):
            w[1, i] *= f
            if w[1, i] > w[2, i] or w[1, i] < w[3, i]:
                need = True
        status |= EE_SPEED_LIMITED
    else:
        need = breaks
    if need:
        status |= VEL_LIMITED | POS_LIMITED
    if has_box:
        hit = False
        for k in range(3):
            hi = gain * (box[1, k] - p[k])
            if hi < -half:
                hi = -half  # from outside: back in at <= half the limit
            lo = gain * (box[0, k] - p[k])
            if lo > half:
                lo = half
            wb[0, k] = hi
            wb[1, k] = lo
            jv = 0.0
            for i in range(n):
                jv += J[k, i] * w[1, i]
            if jv > hi or jv < lo:
                hit = True
        if hit:
            need = True
            status |= WORKSPACE_LIMITED
    if need:
        status |= NEED_QP
    return status
