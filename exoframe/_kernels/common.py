"""Shared pieces of the compiled (numba) per-tick passes: argument types and small kernels several use.

(The compiled quaternion conversions sit beside their Python originals in :mod:`exoframe._kernels.rotations`.)

Every pass is compiled with an explicit signature (so a wrong dtype is a ``TypeError``, never a recompile
inside a tick) built from these types:

* ``F1`` / ``F2``: float64 arrays of 1 / 2 dimensions, any layout (views and slices included);
* ``U1``: a 1-D float64 array that may be unaligned (the fields of the link's message records);
* ``I1``: a 1-D int64 array.

A pass called every tick on arrays whose types are known goes through :func:`entry`, which skips the
dispatcher's per-call type resolution (see there for when that is allowed).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

F1 = nb.types.Array(nb.float64, 1, "A")
F2 = nb.types.Array(nb.float64, 2, "A")
U1 = nb.types.Array(nb.float64, 1, "A", aligned=False)
I1 = nb.types.Array(nb.int64, 1, "A")


def entry(fn):
    """The machine-code entry of ``fn`` (a numba function compiled for one explicit signature), to call
    without the dispatcher.

    Why: on every call the dispatcher resolves each argument's numba type before it can pick the compiled
    version -- ~0.3 us plus ~0.05 us per array on this machine, about 10 us of the teleop tick's ~20
    compiled calls. The entry only unboxes the arguments by its one signature. Unboxing still refuses a
    non-array and an array of another item size (a ``TypeError``), so nothing is read out of bounds, but it
    does not tell float64 from int64, nor check the number of dimensions. So the entry is for call sites
    whose arrays are known to fit the signature: allocated float64 by the caller or by the framework's
    records and never replaced, or converted just before (``np.asarray(x, dtype=float)`` plus a shape
    check). Arrays from outside are checked first, dtype and shape, with :func:`float64_shaped` (the public
    methods do that on every call); the stations check that a plugin wrote into the framework's own arrays
    in place rather than replacing them (an identity test), so those keep their dtype and shape.
    """
    sigs = getattr(fn, "signatures", None)
    if not sigs or len(sigs) != 1:
        raise TypeError(f"entry() needs a numba function compiled for exactly one signature; "
                        f"{getattr(fn, '__name__', fn)!r} has {len(sigs) if sigs else 'no'} signatures")
    return fn.overloads[sigs[0]].entry_point


_F64 = np.dtype(np.float64)


def float64_shaped(shape: tuple, a, b=None, c=None, d=None) -> bool:
    """True if each given argument (up to four; None = not given) is a float64 numpy array of exactly
    ``shape``: the check a public method makes on the arrays it passes to an :func:`entry` (~0.15 us for
    four, against the dispatcher's ~0.5 us). The shape matters as much as the dtype: an entry checks
    neither the number of dimensions nor the lengths, and the passes run without bounds checks, so a
    short or 2-D array would be read and written out of bounds."""
    try:
        return (a.dtype is _F64 and a.shape == shape
                and (b is None or (b.dtype is _F64 and b.shape == shape))
                and (c is None or (c.dtype is _F64 and c.shape == shape))
                and (d is None or (d.dtype is _F64 and d.shape == shape)))
    except AttributeError:  # not an array
        return False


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
