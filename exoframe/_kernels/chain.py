"""The compiled (numba) passes of :mod:`exoframe.kinematics.chain`: a serial chain of revolute joints
evaluated in one pass -- end-effector pose and ``data.J``-convention Jacobians, generalised gravity.

The ``chain`` layout (4 n + 3, 4) and the work array ``kin`` (6, n + 4) are described in
:mod:`exoframe.kinematics.chain`, which builds them from a pinocchio model. The named rows below index the
layout inside the passes (module globals are compile-time constants to numba).
"""

from __future__ import annotations

import math

import numba as nb
from numba.extending import register_jitable

from exoframe._kernels.common import F1, F2
from exoframe._kernels.rotations import matrix_to_quat_xyzw_c

#: rows of joint i's block in ``chain``: placement [R | t] at 4 i .. 4 i + 2, the axis [a, 0] at 4 i + 3
JOINT_ROWS = 4
AXIS_ROW = 3
#: column of a placement's translation t in ``chain``
T_COL = 3


@register_jitable
def kinematics_views(kin, n):
    """(``j_world`` (6, n), ``p`` (3,), ``rot`` (3, 3)): the views of ``kin`` (6, n + 4) that
    :func:`chain_kinematics` fills."""
    return kin[:, :n], kin[3:6, n], kin[0:3, n:n + 3]


@nb.njit(cache=True, nogil=True, inline="always")
def _joint_step(chain, i, qi, r00, r01, r02, r10, r11, r12, r20, r21, r22, px, py, pz):
    """Joint ``i`` from its parent's frame (R, p) in the root frame: the joint's origin o_i and axis w_i in
    the root frame, and its child frame (R X_i Rot(a_i, q_i), o_i), as (o, w, R) flattened."""
    b = JOINT_ROWS * i
    # placement: p += R t; S = R R_i
    tx, ty, tz = chain[b, T_COL], chain[b + 1, T_COL], chain[b + 2, T_COL]
    px, py, pz = (px + r00 * tx + r01 * ty + r02 * tz, py + r10 * tx + r11 * ty + r12 * tz,
                  pz + r20 * tx + r21 * ty + r22 * tz)
    s00 = r00 * chain[b, 0] + r01 * chain[b + 1, 0] + r02 * chain[b + 2, 0]
    s01 = r00 * chain[b, 1] + r01 * chain[b + 1, 1] + r02 * chain[b + 2, 1]
    s02 = r00 * chain[b, 2] + r01 * chain[b + 1, 2] + r02 * chain[b + 2, 2]
    s10 = r10 * chain[b, 0] + r11 * chain[b + 1, 0] + r12 * chain[b + 2, 0]
    s11 = r10 * chain[b, 1] + r11 * chain[b + 1, 1] + r12 * chain[b + 2, 1]
    s12 = r10 * chain[b, 2] + r11 * chain[b + 1, 2] + r12 * chain[b + 2, 2]
    s20 = r20 * chain[b, 0] + r21 * chain[b + 1, 0] + r22 * chain[b + 2, 0]
    s21 = r20 * chain[b, 1] + r21 * chain[b + 1, 1] + r22 * chain[b + 2, 1]
    s22 = r20 * chain[b, 2] + r21 * chain[b + 1, 2] + r22 * chain[b + 2, 2]
    # the joint's axis in the root frame (unchanged by the rotation about it)
    ax, ay, az = chain[b + AXIS_ROW, 0], chain[b + AXIS_ROW, 1], chain[b + AXIS_ROW, 2]
    wx = s00 * ax + s01 * ay + s02 * az
    wy = s10 * ax + s11 * ay + s12 * az
    wz = s20 * ax + s21 * ay + s22 * az
    # R = S Rot(a, q_i), Rodrigues: Rot = c I + s [a]x + (1 - c) a a^T
    c, s = math.cos(qi), math.sin(qi)
    v = 1.0 - c
    m00, m01, m02 = c + v * ax * ax, v * ax * ay - s * az, v * ax * az + s * ay
    m10, m11, m12 = v * ax * ay + s * az, c + v * ay * ay, v * ay * az - s * ax
    m20, m21, m22 = v * ax * az - s * ay, v * ay * az + s * ax, c + v * az * az
    return (px, py, pz, wx, wy, wz,
            s00 * m00 + s01 * m10 + s02 * m20, s00 * m01 + s01 * m11 + s02 * m21, s00 * m02 + s01 * m12 + s02 * m22,
            s10 * m00 + s11 * m10 + s12 * m20, s10 * m01 + s11 * m11 + s12 * m21, s10 * m02 + s11 * m12 + s12 * m22,
            s20 * m00 + s21 * m10 + s22 * m20, s20 * m01 + s21 * m11 + s22 * m21, s20 * m02 + s21 * m12 + s22 * m22)


@nb.njit(nb.void(F2, F1, F2, F1, F2), cache=True, nogil=True, boundscheck=False)
def chain_kinematics(chain, q, j_world, p_out, rot_out):
    """End-effector position ``p_out`` (3,) m and rotation ``rot_out`` (3, 3), and the WORLD joint
    Jacobians ``j_world`` (6, n), of ``chain`` at ``q`` (n,) rad -- what pinocchio's
    ``computeJointJacobians`` + ``updateFramePlacement`` give for the same model."""
    n = q.shape[0]
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    px, py, pz = 0.0, 0.0, 0.0
    for i in range(n):
        (px, py, pz, wx, wy, wz, r00, r01, r02, r10, r11, r12, r20, r21, r22) = _joint_step(
            chain, i, q[i], r00, r01, r02, r10, r11, r12, r20, r21, r22, px, py, pz)
        j_world[0, i] = py * wz - pz * wy  # o x a: the twist of the point at the origin
        j_world[1, i] = pz * wx - px * wz
        j_world[2, i] = px * wy - py * wx
        j_world[3, i], j_world[4, i], j_world[5, i] = wx, wy, wz
    b = JOINT_ROWS * n
    tx, ty, tz = chain[b, T_COL], chain[b + 1, T_COL], chain[b + 2, T_COL]
    p_out[0] = px + r00 * tx + r01 * ty + r02 * tz
    p_out[1] = py + r10 * tx + r11 * ty + r12 * tz
    p_out[2] = pz + r20 * tx + r21 * ty + r22 * tz
    for k in range(3):
        e0, e1, e2 = chain[b, k], chain[b + 1, k], chain[b + 2, k]
        rot_out[0, k] = r00 * e0 + r01 * e1 + r02 * e2
        rot_out[1, k] = r10 * e0 + r11 * e1 + r12 * e2
        rot_out[2, k] = r20 * e0 + r21 * e1 + r22 * e2


@nb.njit(nb.void(F2, F2, F1, F1, F2, F1), cache=True, nogil=True, boundscheck=False)
def chain_gravity(chain, inertial, gravity, q, work, tau_out):
    """Generalised gravity ``tau_out`` (n,) N m of ``chain`` with the bodies ``inertial`` (n, 4) at ``q`` (n,)
    rad under the acceleration ``gravity`` (3,) m/s^2 -- pinocchio's ``computeGeneralizedGravity``.

    With V = -sum_k m_k g . c_k, joint i turns every body k >= i about its axis w_i through o_i, so
    tau_i = dV/dq_i = -sum_{k>=i} m_k g . (w_i x (c_k - o_i)) = -w_i . ((S_i - M_i o_i) x g), where
    S_i = sum_{k>=i} m_k c_k and M_i = sum_{k>=i} m_k: one pass out for o_i, w_i, c_k and one back.
    ``work`` (n, 9) is scratch (rows: o_i, w_i, m_k c_k)."""
    n = q.shape[0]
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    px, py, pz = 0.0, 0.0, 0.0
    for i in range(n):
        (px, py, pz, wx, wy, wz, r00, r01, r02, r10, r11, r12, r20, r21, r22) = _joint_step(
            chain, i, q[i], r00, r01, r02, r10, r11, r12, r20, r21, r22, px, py, pz)
        work[i, 0], work[i, 1], work[i, 2] = px, py, pz
        work[i, 3], work[i, 4], work[i, 5] = wx, wy, wz
        # body i's centre of mass in the root frame, weighted by its mass
        cx, cy, cz, mass = inertial[i, 0], inertial[i, 1], inertial[i, 2], inertial[i, 3]
        work[i, 6] = mass * (px + r00 * cx + r01 * cy + r02 * cz)
        work[i, 7] = mass * (py + r10 * cx + r11 * cy + r12 * cz)
        work[i, 8] = mass * (pz + r20 * cx + r21 * cy + r22 * cz)
    gx, gy, gz = gravity[0], gravity[1], gravity[2]
    sx = sy = sz = 0.0
    total = 0.0
    for i in range(n - 1, -1, -1):
        sx += work[i, 6]
        sy += work[i, 7]
        sz += work[i, 8]
        total += inertial[i, 3]
        dx, dy, dz = sx - total * work[i, 0], sy - total * work[i, 1], sz - total * work[i, 2]
        # -w . (d x g)
        tau_out[i] = -(work[i, 3] * (dy * gz - dz * gy) + work[i, 4] * (dz * gx - dx * gz)
                       + work[i, 5] * (dx * gy - dy * gx))


@nb.njit(nb.void(F2, F1, F2, F1, F1), cache=True, nogil=True, boundscheck=False)
def chain_pose(chain, q, kin, pos_out, quat_out):
    """End-effector position ``pos_out`` (3,) m and orientation ``quat_out`` (4,) (x, y, z, w; w >= 0) of
    ``chain`` at ``q`` (n,) rad, evaluated in the work array ``kin``
    (:func:`~exoframe.kinematics.chain.kinematics_work`)."""
    j_world, p, rot = kinematics_views(kin, q.shape[0])
    chain_kinematics(chain, q, j_world, p, rot)
    pos_out[0], pos_out[1], pos_out[2] = p[0], p[1], p[2]
    matrix_to_quat_xyzw_c(rot, quat_out)
