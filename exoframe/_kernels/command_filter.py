"""The compiled (numba) per-tick pass that :mod:`exoframe.control.command_filter` serves: the master's hand
pose, as the outgoing sample carries it, through two first-order low-pass stages in place.

State array (float64, preallocated by the caller) with the named indices below.
"""

from __future__ import annotations

import math

import numba as nb

from exoframe._kernels.common import F1, U1

ST1_P = 0  # 0, 1, 2: the first stage's position, m
ST1_Q = 3  # 3..6: the first stage's quaternion (x, y, z, w; not normalised)
ST2_P = 7  # 7, 8, 9: the second stage's position (the output before normalising), m
ST2_Q = 10  # 10..13: the second stage's quaternion
PRIMED = 14  # 1 once the stages hold a reading
SIZE = 15


@nb.njit(nb.void(U1, U1, nb.float64, F1), cache=True, nogil=True, boundscheck=False)
def filter_pose(pos, quat, a, st):
    """One tick: ``pos`` (3,) m and the unit quaternion ``quat`` (4,) xyzw, replaced in place by their filtered
    values. Each stage is ``y(k) = y(k-1) + a (x(k) - y(k-1))``, ``a = 1 - exp(-dt / tau)`` (``a = 1``: pass
    through). The first call fills both stages with the reading (no start transient). The quaternion enters
    with the sign nearer the first stage's (q and -q are one rotation); the output quaternion is the second
    stage's, normalised."""
    if st[PRIMED] == 0.0:
        for k in range(3):
            st[ST1_P + k] = pos[k]
            st[ST2_P + k] = pos[k]
        for k in range(4):
            st[ST1_Q + k] = quat[k]
            st[ST2_Q + k] = quat[k]
        st[PRIMED] = 1.0
        return
    for k in range(3):
        st[ST1_P + k] += a * (pos[k] - st[ST1_P + k])
        st[ST2_P + k] += a * (st[ST1_P + k] - st[ST2_P + k])
        pos[k] = st[ST2_P + k]
    d = 0.0
    for k in range(4):
        d += quat[k] * st[ST1_Q + k]
    s = -1.0 if d < 0.0 else 1.0
    n = 0.0
    for k in range(4):
        st[ST1_Q + k] += a * (s * quat[k] - st[ST1_Q + k])
        st[ST2_Q + k] += a * (st[ST1_Q + k] - st[ST2_Q + k])
        n += st[ST2_Q + k] * st[ST2_Q + k]
    n = 1.0 / math.sqrt(n)
    for k in range(4):
        quat[k] = st[ST2_Q + k] * n
