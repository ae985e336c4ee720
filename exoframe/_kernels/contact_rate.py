"""The compiled pass of :mod:`exoframe.control.contact_rate`: the slave command's end-effector linear rate taken
out of its joint rate (all of it, or only its part along a surface normal), its angular rate kept."""

from __future__ import annotations

import math

import numba as nb

from exoframe._kernels.chain import chain_kinematics, kinematics_views
from exoframe._kernels.common import F1, F2, cholesky_solve
from exoframe._kernels.slave_kinematics import base_frame_jacobian

#: damping added to J J^T's diagonal (m^2, rad^2): bounded near a singularity, far below its smallest
#: eigenvalue in a usable posture (the slave impedance's null-space projector uses the same)
DAMPING = 1e-6


@nb.njit(nb.void(F2, F1, F2, F1, F2, F2, F1), cache=True, nogil=True, boundscheck=False)
def base_jacobian6(chain, q, r_bt, p_b, kin, j6, pos):
    """The end-effector's 6 x n Jacobian in the base frame into ``j6``: rows 0-2 the point's linear velocity (the
    safety filter's :func:`~exoframe._kernels.slave_kinematics.base_frame_jacobian`, which also writes the
    position ``pos`` (3,)), rows 3-5 the angular velocity, at the compiled ``chain``'s joints ``q`` (n,)
    (``r_bt`` = R_base^T, ``p_b`` the base origin; ``kin``: work space of
    :func:`~exoframe.kinematics.chain.kinematics_work`)."""
    n = q.shape[0]
    jw, p, rot = kinematics_views(kin, n)
    chain_kinematics(chain, q, jw, p, rot)
    base_frame_jacobian(jw, p, r_bt, p_b, j6[:3], pos)
    for i in range(n):
        wx, wy, wz = jw[3, i], jw[4, i], jw[5, i]
        for k in range(3):
            j6[3 + k, i] = r_bt[k, 0] * wx + r_bt[k, 1] * wy + r_bt[k, 2] * wz


@nb.njit(nb.float64(F2, F1, F2, F1, F2, F1, F1, F1, F2, F2, F1, F1), cache=True, nogil=True, boundscheck=False)
def remove_linear_rate(chain, q, r_bt, p_b, kin, dq, normal, dq_cap, j6, a6, b6, y6):
    """Take the end-effector's linear rate out of the command's joint rate ``dq`` (n,), rad/s, in place, at the
    measured joints ``q`` (n,); return the linear speed removed, m/s (0: none).

    ``normal`` (3,), base frame: a unit surface normal ``n`` takes out only the rate along it, ``(n . v) n``,
    and keeps the tangential one (the slide); all zeros takes out the whole linear rate ``v``.

    With the 6 x n base-frame Jacobian ``J`` (:func:`base_jacobian6`) and ``v = J_v dq``, the change is the
    least-norm ``delta = J^T (J J^T + d I)^-1 [r; 0]`` with ``r`` the rate to take out: ``J (dq - delta)`` has
    lost ``r`` and kept its angular part (to the damping ``d``). Near a singularity ``delta`` can be large in
    joint space, so it is scaled by the largest ``s`` in [0, 1] that keeps every joint within
    ``max(dq_cap_i, |dq_i|)`` (``dq_cap`` (n,), rad/s: the filter's joint speed limits; the command never gets
    faster than the filter allowed); the speed returned is ``s |r|``. ``p_b`` is the base origin (the rates do not
    depend on it); ``j6`` (6, n), ``a6`` (6, 6), ``b6`` and ``y6`` (6,) are work space. A non-positive-definite
    ``J J^T`` leaves ``dq`` as it was (0 returned)."""
    n = q.shape[0]
    base_jacobian6(chain, q, r_bt, p_b, kin, j6, y6[:3])  # (y6: work space until the solve)
    for r in range(6):
        b6[r] = 0.0
    for i in range(n):
        for k in range(3):
            b6[k] += j6[k, i] * dq[i]
    nx, ny, nz = normal[0], normal[1], normal[2]
    if nx != 0.0 or ny != 0.0 or nz != 0.0:  # only the rate along the normal
        vn = b6[0] * nx + b6[1] * ny + b6[2] * nz
        b6[0], b6[1], b6[2] = vn * nx, vn * ny, vn * nz
    speed = math.sqrt(b6[0] * b6[0] + b6[1] * b6[1] + b6[2] * b6[2])
    if speed == 0.0:
        return 0.0
    for r in range(6):
        for s in range(r + 1):
            acc = 0.0
            for i in range(n):
                acc += j6[r, i] * j6[s, i]
            a6[r, s] = acc + (DAMPING if r == s else 0.0)
    if not cholesky_solve(a6, 6, b6, y6):
        return 0.0
    scale = 1.0
    for i in range(n):  # the largest scale that keeps each joint within its cap (or its own rate, if above)
        acc = 0.0
        for r in range(6):
            acc += j6[r, i] * y6[r]
        a = dq[i]
        lim = max(dq_cap[i], abs(a))
        new = a - acc
        if new > lim:
            scale = min(scale, (a - lim) / acc)
        elif new < -lim:
            scale = min(scale, (a + lim) / acc)
    if scale < 0.0:
        scale = 0.0
    for i in range(n):
        acc = 0.0
        for r in range(6):
            acc += j6[r, i] * y6[r]
        dq[i] -= scale * acc
    return scale * speed
