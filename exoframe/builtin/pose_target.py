"""The pose mappings' per-tick target arithmetic, compiled (numba).

Every built-in pose mapping has a target of the same shape:

    p* = A p_h + b                 (A = s R_ms; b = the latched offset)
    R* = L R_h Rr                  (orientation mapped), or R* = R_fixed (orientation off)

with the master's handle position p_h and orientation R_h (from its quaternion, normalised on the fly).
The scaled-pose mapping (eq. 5) has L = R_ms, Rr = R_h0^T R_ms^T R_r0; the workspace mapping adds its own
offsets and index rotation. :class:`PoseTarget` holds A, b, L, Rr, R_fixed and evaluates the target with
one call; :func:`advance_joint_target` is the step after the IK: the target's joint rate by finite
difference, and the warm start moved on.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numba.extending import register_jitable

from exoframe._kernels.common import F1, F2, U1, entry, float64_shaped
from exoframe._kernels.rotations import matrix_to_quat_xyzw_c, quat_xyzw_to_matrix_c

_V3, _V4, _M3 = (3,), (4,), (3, 3)  # position, quaternion, rotation shapes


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


#: evaluate() checks the arrays it is given, then calls the pass without per-call type resolution
_pose_target = entry(pose_target)
#: :func:`advance_joint_target` for the pose mappings, on the result record (framework-allocated) and their
#: own arrays: no per-call type resolution
advance_joint_target_entry = entry(advance_joint_target)


class PoseTarget:
    """A, b (3, 3), (3,); L, Rr, R_fixed (3, 3) of the module docstring, and :meth:`evaluate`."""

    __slots__ = ("a", "b", "left", "right", "fixed", "orient", "rot", "_mats")

    def __init__(self, orient: bool) -> None:
        # the five matrices are views of one (19, 3) array (see pose_target); write them in place ([:] =)
        self._mats = np.zeros((19, 3))
        self.a, self.b, self.left, self.right, self.fixed = target_matrices(self._mats)
        for mat in (self.a, self.left, self.right, self.fixed):
            mat[:] = np.eye(3)
        self.orient = bool(orient)
        #: R* of the last evaluation (3, 3)
        self.rot = np.eye(3)

    def evaluate(self, pos_h_m: np.ndarray, quat_h_xyzw: np.ndarray, p_out: np.ndarray,
                 quat_out: np.ndarray, rot_out: np.ndarray | None = None) -> None:
        """The target for the master pose (p_h (3,) m, quaternion (4,)): p* into ``p_out``, R* into
        ``rot_out`` (default :attr:`rot`; any strided (3, 3) view, e.g. of a 4x4 pose) and its quaternion
        into ``quat_out``."""
        rot = self.rot if rot_out is None else rot_out
        if not (float64_shaped(_V3, pos_h_m, p_out) and float64_shaped(_V4, quat_h_xyzw, quat_out)
                and float64_shaped(_M3, rot)):
            raise TypeError("PoseTarget.evaluate takes float64 numpy arrays: positions (3,), quaternions (4,), "
                            "rotation (3, 3)")
        _pose_target(pos_h_m, quat_h_xyzw, self._mats, self.orient, p_out, rot, quat_out)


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
    :func:`advance_joint_target`. Returns False (and writes nothing) if any gathered value is not finite."""
    for i in range(idx.shape[0]):
        if not math.isfinite(q_full[idx[i]]):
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
