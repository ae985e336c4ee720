"""The handle's Jacobian (LOCAL_WORLD_ALIGNED) and orientation quaternion from pinocchio's world-frame
joint Jacobians, in one compiled pass (numba).

After ``computeJointJacobians`` pinocchio's ``data.J`` (6, nv) holds each joint's motion axis as a spatial
vector [v; w] in the world frame, v being the velocity of the point at the world origin. The handle sits on
the last joint of a serial chain, so every column supports it, and its origin p moves at v + w x p:

    J_LWA = [J_v + J_w x p ; J_w]     (column by column)

This replaces ``getFrameJacobian`` (which allocates a new 6x7 array each call) plus a copy, and the
rotation-to-quaternion conversion (:func:`exoframe.kinematics.rotations.matrix_to_quat_xyzw`, compiled here), with
one call. The result is checked against finite differences of the FK in the tests.
"""

from __future__ import annotations

import numba as nb

from exoframe._kernels.common import F1, F2, point_velocity_column
from exoframe.kinematics.compiled_chain import chain_gravity, chain_kinematics, kinematics_views
from exoframe.kinematics.rotations import matrix_to_quat_xyzw_c


@nb.njit(nb.void(F2, F1, F2, F2, F1), cache=True, nogil=True, boundscheck=False)
def handle_jacobian_and_quat(j_world, p, rot, jac_out, quat_out):
    """``jac_out`` (6, n) = the LOCAL_WORLD_ALIGNED Jacobian at point ``p`` (3,) from ``j_world`` (6, n);
    ``quat_out`` (4,) = the unit quaternion (x, y, z, w; w >= 0) of ``rot`` (3, 3)."""
    px, py, pz = p[0], p[1], p[2]
    for i in range(j_world.shape[1]):
        jac_out[0, i], jac_out[1, i], jac_out[2, i] = point_velocity_column(j_world, i, px, py, pz)
        jac_out[3, i], jac_out[4, i], jac_out[5, i] = j_world[3, i], j_world[4, i], j_world[5, i]
    matrix_to_quat_xyzw_c(rot, quat_out)


@nb.njit(nb.void(F2, F2, F1, F1, F2, F2, F2, F1, F1), cache=True, nogil=True, boundscheck=False)
def handle_state(chain, inertial, gravity, q, kin, gwork, jac_out, quat_out, gravity_out):
    """The exo model's whole per-tick update in one pass: the chain's kinematics at ``q`` into ``kin``
    (:func:`~exoframe.kinematics.compiled_chain.kinematics_views`: handle position and rotation), the handle's
    Jacobian and quaternion (:func:`handle_jacobian_and_quat`) and G(q) (``gravity_out``, N m, from
    :func:`~exoframe.kinematics.compiled_chain.chain_gravity` with the bodies ``inertial`` and scratch ``gwork``)."""
    j_world, p, rot = kinematics_views(kin, q.shape[0])
    chain_kinematics(chain, q, j_world, p, rot)
    handle_jacobian_and_quat(j_world, p, rot, jac_out, quat_out)
    chain_gravity(chain, inertial, gravity, q, gwork, gravity_out)
