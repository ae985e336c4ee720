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



@nb.njit(nb.int64(F1), cache=True, nogil=True, boundscheck=False)
def first_nonfinite(a):
    """The index of the first NaN / inf entry of ``a``, or -1 if every entry is finite."""
    for i in range(a.shape[0]):
        if not math.isfinite(a[i]):
            return i
    return -1


@nb.njit(nb.int64(F1, F1), cache=True, nogil=True, boundscheck=False)
def accept_reading(reading, last):
    """Check the robot's packed reading (the station's q, dq, end-effector position and quaternion, one
    array): all finite, it is copied into ``last`` (same shape) and -1 returned; otherwise ``last`` (the last
    finite reading) is copied back over it and the index of its first non-finite entry returned."""
    bad = first_nonfinite(reading)
    if bad < 0:
        last[:] = reading
    else:
        reading[:] = last
    return bad
