"""The compiled (numba) per-tick passes of the pose mappings, served by :mod:`exoframe.kinds.pose_mapping`.

The target p* = A p_h + b, R* = L R_h Rr (or R_fixed) of :class:`exoframe.kinds.pose_mapping.PoseTarget`
(its matrices packed in one array), the joint-rate update after an IK solve, and for a solver with its own
configuration vector (a QP) the joint gather, the pose residual and the reached test in one pass.
"""

from __future__ import annotations

import math

import numba as nb
from numba.extending import register_jitable

from exoframe._kernels.common import F1, F2, U1
from exoframe._kernels.rotations import matrix_to_quat_xyzw_c, quat_xyzw_to_matrix_c

#: rows of the packed target array: a (0-2), b (3), left (4-6), right (7-9), fixed (10-12), scratch (13-18)
TARGET_ROWS = 19


@register_jitable
def target_matrices(mats):
    """The views (a, b, left, right, fixed) of the packed (19, 3) array; rows 13-18 are scratch."""
    return mats[0:3], mats[3], mats[4:7], mats[7:10], mats[10:13]


@nb.njit(nb.void(U1, U1, F2, nb.boolean, U1, F2, U1), cache=True, nogil=True, boundscheck=False)
def pose_target(pos_h, quat_h, mats, orient, p_out, rot_out, quat_out):
    """p_out = a pos_h + b; rot_out = left R(quat_h) right (``orient``) or ``fixed``; quat_out its quaternion.

    ``mats`` (19, 3) holds, by rows, a (0-2), b (3), left (4-6), right (7-9), fixed (10-12) and scratch for
    R_h and left R_h (13-18): one array, so the call checks one argument instead of six."""
    a, b, left, right, fixed = target_matrices(mats)
    for i in range(3):
        p_out[i] = a[i, 0] * pos_h[0] + a[i, 1] * pos_h[1] + a[i, 2] * pos_h[2] + b[i]
    if orient:
        rh = mats[13:16]
        lr = mats[16:19]
        quat_xyzw_to_matrix_c(quat_h, rh)
        for i in range(3):
            for k in range(3):
                lr[i, k] = left[i, 0] * rh[0, k] + left[i, 1] * rh[1, k] + left[i, 2] * rh[2, k]
        for i in range(3):
            for k in range(3):
                rot_out[i, k] = lr[i, 0] * right[0, k] + lr[i, 1] * right[1, k] + lr[i, 2] * right[2, k]
    else:
        for i in range(3):
            for k in range(3):
                rot_out[i, k] = fixed[i, k]
    matrix_to_quat_xyzw_c(rot_out, quat_out)


@nb.njit(nb.void(F1, F1, nb.float64, F1), cache=True, nogil=True, boundscheck=False)
def advance_joint_target(q, q_prev, inv_dt, dq_out):
    """``dq_out`` = (q - q_prev) inv_dt (rad/s), then ``q_prev`` = q."""
    for i in range(q.shape[0]):
        dq_out[i] = (q[i] - q_prev[i]) * inv_dt
        q_prev[i] = q[i]


@nb.njit(nb.void(F2, F2, F1), cache=True, nogil=True, boundscheck=False)
def pose_residual(t_a, t_b, out):
    """``out`` (2,) = [position distance (m), rotation angle (rad)] between homogeneous poses ``t_a``,
    ``t_b`` (4, 4); the angle from trace(R_a^T R_b) = sum(R_a * R_b)."""
    d0, d1, d2 = t_a[0, 3] - t_b[0, 3], t_a[1, 3] - t_b[1, 3], t_a[2, 3] - t_b[2, 3]
    out[0] = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    tr = 0.0
    for i in range(3):
        for k in range(3):
            tr += t_a[i, k] * t_b[i, k]
    c = 0.5 * (tr - 1.0)
    out[1] = math.acos(1.0 if c > 1.0 else (-1.0 if c < -1.0 else c))


@nb.njit(nb.boolean(F1, nb.types.Array(nb.intp, 1, "A"), F1, F1, nb.float64, F1), cache=True, nogil=True,
         boundscheck=False)
def gather_joint_target(q_full, idx, q_out, q_prev, inv_dt, dq_out):
    """An IK solver's full configuration -> the arm's joint target: ``q_out = q_full[idx]``, then as
    :func:`advance_joint_target`. Returns False (and writes nothing) if any gathered value is not finite
    or an index is outside ``q_full``."""
    n_full = q_full.shape[0]
    for i in range(idx.shape[0]):  # an index outside q_full is refused like a non-finite value
        if not 0 <= idx[i] < n_full or not math.isfinite(q_full[idx[i]]):
            return False
    for i in range(idx.shape[0]):
        v = q_full[idx[i]]
        q_out[i] = v
        dq_out[i] = (v - q_prev[i]) * inv_dt
        q_prev[i] = v
    return True


#: :func:`accept_solution` results
SOLUTION_REACHED, SOLUTION_NOT_REACHED, SOLUTION_NONFINITE = 0, 1, 2


@nb.njit(nb.int64(F1, nb.types.Array(nb.intp, 1, "A"), F2, F2, F1, F1, F1, nb.float64, F1, F1), cache=True,
         nogil=True, boundscheck=False)
def accept_solution(q_full, idx, t_ee, t_target, tol, q_out, q_prev, inv_dt, dq_out, res):
    """After an IK solver's step: :func:`gather_joint_target`, then :func:`pose_residual` of the reached
    end-effector pose ``t_ee`` against ``t_target`` (4, 4) into ``res`` (2,) [m, rad], judged against
    ``tol`` (2,) [m, rad]. Returns SOLUTION_REACHED / SOLUTION_NOT_REACHED, or SOLUTION_NONFINITE (nothing
    written: the caller must keep the previous target)."""
    if not gather_joint_target(q_full, idx, q_out, q_prev, inv_dt, dq_out):
        return SOLUTION_NONFINITE
    pose_residual(t_ee, t_target, res)
    return SOLUTION_REACHED if res[0] <= tol[0] and res[1] <= tol[1] else SOLUTION_NOT_REACHED
