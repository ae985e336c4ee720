"""Both arm-length extensions moved in one compiled pass (numba): the per-tick part of a live arm-length change.

An extension of length L (m) moves its child joint to z0 + L and the slider's mass with it: the merged body's
COM z is linear in L and its rotational inertia about the COM gets the parallel-axis terms of the moved
slider (see :class:`exoframe.exo.model._Extension`, which derives the constants). :func:`place_extensions`
writes the new values straight into pinocchio's own arrays (the child placement's translation and the
body's lever are views of the model) and the two 3x3 inertia buffers; the caller then hands each buffer to
its pinocchio ``Inertia`` (the one write that needs a setter).

``k`` (2, 12) rows, one per extension: child_z0, cs0_z, mp/m, cp_z, ms/m, mu, Ixx0, Iyy0, Ixz0, dx, Iyz0, dy.
"""

from __future__ import annotations

import numba as nb

from exoframe._kernels.common import F1, F2


@nb.njit(cache=True, nogil=True, inline="always")
def _place(length_m, k, r, child_t, lever, b):
    child_t[2] = k[r, 0] + length_m
    cs_z = k[r, 1] + length_m
    lever[2] = k[r, 2] * k[r, 3] + k[r, 4] * cs_z
    dz = cs_z - k[r, 3]
    mu_dz = k[r, 5] * dz
    b[0, 0] = k[r, 6] + mu_dz * dz
    b[1, 1] = k[r, 7] + mu_dz * dz
    b[0, 2] = b[2, 0] = k[r, 8] - mu_dz * k[r, 9]
    b[1, 2] = b[2, 1] = k[r, 10] - mu_dz * k[r, 11]


@nb.njit(nb.void(nb.float64, nb.float64, F2, F1, F1, F2, F1, F1, F2), cache=True, nogil=True,
         boundscheck=False)
def place_extensions(upper_m, forearm_m, k, child_t_u, lever_u, buf_u, child_t_f, lever_f, buf_f):
    """Upper-arm and forearm extensions to ``upper_m`` / ``forearm_m`` (m), in place (layouts above)."""
    _place(upper_m, k, 0, child_t_u, lever_u, buf_u)
    _place(forearm_m, k, 1, child_t_f, lever_f, buf_f)
