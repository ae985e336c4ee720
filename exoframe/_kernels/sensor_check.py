"""The compiled (numba) pass of :mod:`exoframe.safety.sensor_check`: one master reading checked.

:func:`check_reading` is :meth:`exoframe.safety.sensor_check.MasterSensorCheck.check`'s arithmetic: finite
values, joint range (+margin), speed, position step since the last accepted reading, and the arm lengths
(range and jump; NaN = not sensed). A rejected reading does not become the next step's reference.

``par`` (:data:`PAR_SIZE`,) = [``SPEED_MAX`` an impossible speed (rad/s), ``STEP_MAX`` the largest step per
tick (rad), ``ARM_JUMP_MAX`` the largest arm-length jump (m)]; ``lim`` (2, n + 2) rows ``LO``, ``HI`` for
the n joints (rad) then the 2 arm segments (m); ``prev`` (n + 2,) the last accepted joints and arm lengths
(read and written); ``where`` (1,) int64 receives the failing index (joint i, or n + k for arm segment k).
"""

from __future__ import annotations

import math

import numba as nb

from exoframe._kernels.common import F1, F2, I1

#: the check's result codes (:mod:`exoframe.safety.sensor_check` re-exports them)
OK = 0
NONFINITE = 1
OUT_OF_RANGE = 2
IMPOSSIBLE_VELOCITY = 3
ARM_LENGTH_JUMP = 4

#: entries of ``par``
SPEED_MAX, STEP_MAX, ARM_JUMP_MAX = 0, 1, 2
PAR_SIZE = 3
#: rows of ``lim``
LO, HI = 0, 1
#: the arm segments after the joints in ``lim`` and ``prev``: upper arm, forearm
ARM_SEGMENTS = 2


@nb.njit(nb.int64(F1, F1, F1, nb.boolean, F1, F2, F1, nb.boolean, I1), cache=True, nogil=True,
         boundscheck=False)
def check_reading(q, dq, arm, has_arm, par, lim, prev, primed, where):
    """0 if the reading is credible, else a code (module constants), the index in ``where[0]``."""
    n = q.shape[0]
    for i in range(n):
        if not (math.isfinite(q[i]) and math.isfinite(dq[i])):
            where[0] = i
            return NONFINITE
    for i in range(n):
        x = q[i]
        if x < lim[LO, i] or x > lim[HI, i]:
            where[0] = i
            return OUT_OF_RANGE
        if abs(dq[i]) > par[SPEED_MAX] or (primed and abs(x - prev[i]) > par[STEP_MAX]):
            where[0] = i
            return IMPOSSIBLE_VELOCITY
    if has_arm:
        for k in range(ARM_SEGMENTS):
            length = arm[k]
            j = n + k
            if length != length:  # NaN: not sensed
                continue
            if not math.isfinite(length):
                where[0] = j
                return NONFINITE
            if length < lim[LO, j] or length > lim[HI, j]:
                where[0] = j
                return OUT_OF_RANGE
            if prev[j] == prev[j] and abs(length - prev[j]) > par[ARM_JUMP_MAX]:
                where[0] = j
                return ARM_LENGTH_JUMP
        for k in range(ARM_SEGMENTS):
            prev[n + k] = arm[k]
    for i in range(n):
        prev[i] = q[i]
    return OK
