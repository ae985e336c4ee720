"""The compiled pass of :mod:`exoframe.safety.overspeed`: per-joint counters of readings over the speed limit.

``par`` (:data:`PAR_ROWS`, n) rows: the speed limit and the margin speed (rad/s). ``count`` (2, n) int64, read
and written: two leaky counts per joint. The first rises by 1 on a reading above the limit and falls by 1 on one
below it (never below 0); the second rises by ``margin_up`` on a reading above the margin and falls by 1 on one
below it. Returns the first joint whose count reached its bound (``over_n``, ``margin_n``) plus one; 0 if none.
A leaky count, not a run length: a joint that flips above and below the margin on alternate readings (a wrist
chattering at its end stop under a runaway torque) is caught as surely as one that stays above it.
"""

from __future__ import annotations

import numba as nb

from exoframe._kernels.common import F1, F2

I2 = nb.types.Array(nb.int64, 2, "A")
#: rows of ``par``
LIMIT, MARGIN = 0, 1
PAR_ROWS = 2


@nb.njit(nb.int64(F1, F2, I2, nb.int64, nb.int64, nb.int64), cache=True, nogil=True, boundscheck=False)
def overspeed_pass(dq, par, count, over_n, margin_up, margin_n):
    """Update the counters with one reading ``dq`` (rad/s); the tripped joint + 1, or 0."""
    hit = 0
    for i in range(dq.shape[0]):
        v = abs(dq[i])
        if v > par[LIMIT, i]:
            count[0, i] += 1
        elif count[0, i] > 0:
            count[0, i] -= 1
        if v > par[MARGIN, i]:
            count[1, i] += margin_up
        elif count[1, i] > 0:
            count[1, i] -= 1
        if hit == 0 and (count[0, i] >= over_n or count[1, i] >= margin_n):
            hit = i + 1
    return hit
