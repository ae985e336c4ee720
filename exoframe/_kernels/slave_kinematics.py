"""The compiled (numba) passes of :mod:`exoframe.safety.slave_kinematics`: the slave end-effector's
positional Jacobian and position in the base frame, for the QP safety filter."""

from __future__ import annotations

import numba as nb

from exoframe._kernels.chain import chain_kinematics, kinematics_views
from exoframe._kernels.common import F1, F2, point_velocity_column


@nb.njit(nb.void(F2, F1, F2, F1, F2, F1), cache=True, nogil=True, boundscheck=False)
def base_frame_jacobian(j_world, p_world, r_bt, p_b, jac_out, pos_out):
    """From pinocchio's world-frame joint Jacobians ``j_world`` (6, n) (every joint supporting the
    end-effector) and the end-effector position ``p_world``: the positional Jacobian of the end-effector
    point, rotated into the base frame (``r_bt`` = R_base^T), and the position in the base frame.
    The point's velocity is v + w x p, so column i is R_bt (J_v,i + J_w,i x p)."""
    px, py, pz = p_world[0], p_world[1], p_world[2]
    for i in range(j_world.shape[1]):
        c0, c1, c2 = point_velocity_column(j_world, i, px, py, pz)
        for k in range(3):
            jac_out[k, i] = r_bt[k, 0] * c0 + r_bt[k, 1] * c1 + r_bt[k, 2] * c2
    d0, d1, d2 = px - p_b[0], py - p_b[1], pz - p_b[2]
    for k in range(3):
        pos_out[k] = r_bt[k, 0] * d0 + r_bt[k, 1] * d1 + r_bt[k, 2] * d2


@nb.njit(nb.void(F2, F1, F2, F1, F2, F2, F1), cache=True, nogil=True, boundscheck=False)
def chain_base_jacobian(chain, q, r_bt, p_b, kin, jac_out, pos_out):
    """:func:`base_frame_jacobian` at the kinematics of the compiled chain (one call instead of two
    pinocchio calls and a pass); ``kin`` (:func:`~exoframe.kinematics.chain.kinematics_work`) is work space."""
    jw, p, rot = kinematics_views(kin, q.shape[0])
    chain_kinematics(chain, q, jw, p, rot)
    base_frame_jacobian(jw, p, r_bt, p_b, jac_out, pos_out)
