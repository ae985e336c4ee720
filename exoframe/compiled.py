"""Shared pieces of the compiled (numba) per-tick passes: argument types and small kernels several use.

(The compiled quaternion conversions sit beside their Python originals in :mod:`exoframe.ik.rotations`.)

Every pass is compiled with an explicit signature (so a wrong dtype is a ``TypeError``, never a recompile
inside a tick) built from these types:

* ``F1`` / ``F2``: float64 arrays of 1 / 2 dimensions, any layout (views and slices included);
* ``U1``: a 1-D float64 array that may be unaligned (the fields of the link's message records);
* ``I1``: a 1-D int64 array.
"""

from __future__ import annotations

import math

import numba as nb

F1 = nb.types.Array(nb.float64, 1, "A")
F2 = nb.types.Array(nb.float64, 2, "A")
U1 = nb.types.Array(nb.float64, 1, "A", aligned=False)
I1 = nb.types.Array(nb.int64, 1, "A")


@nb.njit(cache=True, nogil=True, inline="always")
def point_velocity_column(j_world, i, px, py, pz):
    """Column ``i`` of the linear Jacobian of the point p = (px, py, pz), from pinocchio's world-frame joint
    Jacobians ``j_world`` (6, n) (``data.J``: [v; w] of the point at the world origin): v + w x p."""
    wx, wy, wz = j_world[3, i], j_world[4, i], j_world[5, i]
    return (j_world[0, i] + wy * pz - wz * py, j_world[1, i] + wz * px - wx * pz,
            j_world[2, i] + wx * py - wy * px)


@nb.njit(nb.boolean(F1), cache=True, nogil=True, boundscheck=False)
def all_finite(a):
    """True if every entry of ``a`` is finite (no NaN, no +-inf)."""
    for i in range(a.shape[0]):
        if not math.isfinite(a[i]):
            return False
    return True


@nb.njit(cache=True, nogil=True)
def cholesky_solve(a, r, b, y):
    """Solve a y = b for symmetric positive-definite a (its leading r x r block; only the lower triangle is
    read, and overwritten by the Cholesky factor); False (y undefined) if a is not positive definite."""
    for j in range(r):
        s = a[j, j]
        for k in range(j):
            s -= a[j, k] * a[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        a[j, j] = d
        for i in range(j + 1, r):
            s = a[i, j]
            for k in range(j):
                s -= a[i, k] * a[j, k]
            a[i, j] = s / d
    for i in range(r):  # L z = b
        s = b[i]
        for k in range(i):
            s -= a[i, k] * y[k]
        y[i] = s / a[i, i]
    for i in range(r - 1, -1, -1):  # L^T y = z
        s = y[i]
        for k in range(i + 1, r):
            s -= a[k, i] * y[k]
        y[i] = s / a[i, i]
    return True
