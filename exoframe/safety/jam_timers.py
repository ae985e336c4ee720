"""The jam detector's per-tick timers, compiled (numba).

:func:`jam_timers` is :meth:`exoframe.safety.jam.JamDetector.update`'s arithmetic: per joint, a stall timer
(commanded torque high -- or unknown -- while the joint does not move and its tracking error stays large;
restarted while the error shrinks) and a model-mismatch timer (measured minus model torque beyond a
threshold; NaN never counts). Timers hold the start time, NaN when idle.

``par`` (2, n) rows: high-torque threshold, mismatch threshold (N m); ``sc`` (4,) = [still speed (rad/s),
tracking error (rad), stall time (s), mismatch time (s)]; ``timers`` (3, n), read and written: stall start,
error at stall start, mismatch start. Returns 0, 1 (stall) or 2 (mismatch), the joint in ``where[0]``.
"""

from __future__ import annotations

import math

import numba as nb

from exoframe._kernels.common import F1, F2, I1

OK, STALL, MISMATCH = 0, 1, 2


@nb.njit(nb.int64(nb.float64, F1, F1, F1, F1, nb.boolean, F1, F1, nb.boolean, F2, F1, F2, I1),
         cache=True, nogil=True, boundscheck=False)
def jam_timers(t_s, q, dq, q_d, tau_cmd, has_tau, tau_meas, tau_model, has_mismatch, par, sc, timers, where):
    """Advance the timers at ``t_s`` (see the module docstring)."""
    n = q.shape[0]
    for i in range(n):
        err = abs(q_d[i] - q[i])
        high = (not has_tau) or abs(tau_cmd[i]) >= par[0, i]
        if high and abs(dq[i]) < sc[0] and err >= sc[1]:
            if timers[0, i] != timers[0, i]:  # NaN: the condition starts now
                timers[0, i] = t_s
                timers[1, i] = err
            elif err < timers[1, i] - sc[1]:  # error shrinking: the joint is getting there after all
                timers[0, i] = t_s
                timers[1, i] = err
            elif t_s - timers[0, i] >= sc[2]:
                where[0] = i
                return STALL
        else:
            timers[0, i] = math.nan
    if has_mismatch:
        for i in range(n):
            d = tau_meas[i] - tau_model[i]
            if d == d and abs(d) >= par[1, i]:
                if timers[2, i] != timers[2, i]:
                    timers[2, i] = t_s
                elif t_s - timers[2, i] >= sc[3]:
                    where[0] = i
                    return MISMATCH
            else:
                timers[2, i] = math.nan
    return OK
