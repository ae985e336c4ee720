"""The compiled (numba) passes of the slave station (:mod:`exoframe.runtime.slave`): the slave's contact
wrench re-expressed in the master's base frame, and the finite checks of the robot's reading and of the
mapping's result (one call each per tick).

The slave reports F_ext in its own base frame; the master's force feedback needs it in the exoskeleton's
base frame, through the mapping's own base rotation: F_m = R_ms^T F_s, M_m = R_ms^T M_s.
"""

from __future__ import annotations

import math

import numba as nb

from exoframe._kernels.common import F1, F2, U1


@nb.njit(nb.boolean(F2, U1, U1), cache=True, nogil=True, boundscheck=False)
def wrench_to_master(r_ms, w_slave, w_master):
    """``w_master`` (6,) = [R_ms^T f; R_ms^T m] of ``w_slave`` (6,) [N, N m]; False (and zeros written) if
    the slave's wrench is not finite."""
    for i in range(6):
        if not math.isfinite(w_slave[i]):
            for k in range(6):
                w_master[k] = 0.0
            return False
    for h in (0, 3):
        a, b, c = w_slave[h], w_slave[h + 1], w_slave[h + 2]
        for k in range(3):
            w_master[h + k] = r_ms[0, k] * a + r_ms[1, k] * b + r_ms[2, k] * c
    return True


@nb.njit(nb.int64(F1, F1, F1, F1, F1, F1, F1, F1), cache=True, nogil=True, boundscheck=False)
def accept_reading(q, dq, pos, quat, last_q, last_dq, last_pos, last_quat):
    """Check a slave reading (``q``, ``dq`` (n,), ``pos`` (3,), ``quat`` (4,)): all finite, it is copied into
    the ``last_*`` arrays (same shapes) and 0 returned; otherwise the last finite reading is copied back over
    all four and the 1-based index of the first non-finite array is returned (1 q, 2 dq, 3 pos, 4 quat)."""
    bad = 0
    for i in range(q.shape[0]):
        if not (math.isfinite(q[i]) and math.isfinite(dq[i])):
            bad = 1 if not math.isfinite(q[i]) else 2
            break
    if bad == 0:
        for i in range(3):
            if not math.isfinite(pos[i]):
                bad = 3
                break
    if bad == 0:
        for i in range(4):
            if not math.isfinite(quat[i]):
                bad = 4
                break
    if bad == 0:
        last_q[:] = q
        last_dq[:] = dq
        last_pos[:] = pos
        last_quat[:] = quat
    else:
        q[:] = last_q
        dq[:] = last_dq
        pos[:] = last_pos
        quat[:] = last_quat
    return bad


@nb.njit(nb.int64(F1, F1, F1), cache=True, nogil=True, boundscheck=False)
def result_nonfinite(q, target_pos, target_quat):
    """0 if the mapping's joint target ``q`` (n,) and target pose (``target_pos`` (3,), ``target_quat`` (4,))
    are finite; else the 1-based index of the first array holding a NaN or an infinity."""
    for i in range(q.shape[0]):
        if not math.isfinite(q[i]):
            return 1
    for i in range(3):
        if not math.isfinite(target_pos[i]):
            return 2
    for i in range(4):
        if not math.isfinite(target_quat[i]):
            return 3
    return 0
