"""The compiled (numba) passes of :mod:`exoframe.exo.model`: the handle frame and G(q) of one update, the
simulated operator's position IK, and the arm-length extensions written in place.

**Handle frame.** After the chain's kinematics (or pinocchio's ``computeJointJacobians``) ``j_world``
(6, nv) holds each joint's motion axis as a spatial vector [v; w] in the world frame, v being the velocity
of the point at the world origin. The handle sits on the last joint of a serial chain, so every column
supports it, and its origin p moves at v + w x p:

    J_LWA = [J_v + J_w x p ; J_w]     (column by column)

This replaces ``getFrameJacobian`` (which allocates a new 6x7 array each call) plus a copy, and the
rotation-to-quaternion conversion, with one call. The result is checked against finite differences of the
FK in the tests.

**Position IK** (:meth:`exoframe.exo.model.ExoModel.ik_position`; the simulated operator's arm follows the
figure-eight through it, every tick): the exo's compiled chain alternating with one step

    e  = p* - p                                   (handle position error, m)
    z  = k (q_home - q)                           (posture pull)
    dq = J^T (J J^T + lambda^2 I)^-1 (e - J z) + z
       = J+ e + (I - J+ J) z                      (the posture term in the task's damped null space)

with J the handle's positional LOCAL_WORLD_ALIGNED Jacobian, the step norm capped and q clipped to the
joint limits. Layouts: ``par`` (:data:`IK_PAR_SIZE`,) indexed by ``IK_*``; ``joints`` (3, n) rows
:data:`HOME`, :data:`Q_MIN`, :data:`Q_MAX` (rad); ``st`` (1,) = the best error so far (m, its q kept in
``best``); ``scratch`` (4, n + 5) work space (:func:`ik_scratch_views`).

**Extensions.** An extension of length L (m) moves its child joint to z0 + L and the slider's mass with it:
the merged body's COM z is linear in L and its rotational inertia about the COM gets the parallel-axis terms
of the moved slider (:class:`exoframe.exo.model._Extension` derives the constants). :func:`place_extensions`
writes the new values straight into pinocchio's own arrays (the child placement's translation and the
body's lever are views of the model) and the two 3x3 inertia buffers; the caller then hands each buffer to
its pinocchio ``Inertia`` (the one write that needs a setter). ``k`` (2, :data:`EXT_SIZE`): one row per
extension (:data:`UPPER_ARM`, :data:`FOREARM`), columns indexed by ``EXT_*``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numba.extending import register_jitable

from exoframe._kernels.chain import chain_gravity, chain_kinematics, kinematics_views
from exoframe._kernels.common import F1, F2, all_finite, cholesky_solve, point_velocity_column
from exoframe._kernels.newton import REACHED, STEPPED, STOPPED
from exoframe._kernels.rotations import matrix_to_quat_xyzw_c

#: ``par`` of the position IK: lambda^2 (m^2), posture gain k, largest step norm (rad), tolerance (m),
#: iteration cap (a count, held as a float)
IK_DAMPING2, IK_POSTURE_GAIN, IK_MAX_STEP, IK_TOL, IK_ITERS = 0, 1, 2, 3, 4
IK_PAR_SIZE = 5
#: rows of the position IK's ``joints`` table (rad)
HOME, Q_MIN, Q_MAX = 0, 1, 2
#: ``st`` of the position IK: the best handle error so far (m)
IK_BEST_ERR = 0

#: rows of ``k`` in :func:`place_extensions`
UPPER_ARM, FOREARM = 0, 1
#: columns of ``k``: the child joint's z at L = 0 (m), the slider's COM z at L = 0 (m), the parent body's
#: mass fraction, its COM z (m), the slider's mass fraction, the reduced mass (kg), the L-independent parts
#: of Ixx, Iyy, Ixz, Iyz (kg m^2) and the slider's COM offsets dx, dy from the parent's (m)
(EXT_CHILD_Z0, EXT_SLIDER_Z0, EXT_PARENT_FRAC, EXT_PARENT_COM_Z, EXT_SLIDER_FRAC, EXT_MU, EXT_IXX0,
 EXT_IYY0, EXT_IXZ0, EXT_DX, EXT_IYZ0, EXT_DY) = range(12)
EXT_SIZE = 12


# --- handle frame ------------------------------------------------------------------------------------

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
    (:func:`~exoframe._kernels.chain.kinematics_views`: handle position and rotation), the handle's
    Jacobian and quaternion (:func:`handle_jacobian_and_quat`) and G(q) (``gravity_out``, N m, from
    :func:`~exoframe._kernels.chain.chain_gravity` with the bodies ``inertial`` and scratch ``gwork``)."""
    j_world, p, rot = kinematics_views(kin, q.shape[0])
    chain_kinematics(chain, q, j_world, p, rot)
    handle_jacobian_and_quat(j_world, p, rot, jac_out, quat_out)
    chain_gravity(chain, inertial, gravity, q, gwork, gravity_out)


# --- position IK ---------------------------------------------------------------------------------------
def ik_scratch(n: int):
    """The position IK's work array (4, n + 5) (:func:`ik_scratch_views`)."""
    return np.zeros((4, n + 5))


@register_jitable
def ik_scratch_views(scratch, n):
    """(``jp`` (3, n) the positional Jacobian, ``z`` (n,) the posture pull then the step, ``a`` (3, 5) the
    normal matrix with the right-hand side and the solution in its last two columns) of ``scratch``."""
    return scratch[:3, :n], scratch[3, :n], scratch[:3, n:n + 5]


@nb.njit(cache=True, nogil=True, inline="always")
def _judge(p, target, q, best, st):
    """The handle's position error (m) at ``q``; ``q`` is kept in ``best`` (and its error in ``st``)
    if it is the best so far."""
    e0, e1, e2 = target[0] - p[0], target[1] - p[1], target[2] - p[2]
    err = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    if err < st[IK_BEST_ERR]:  # False for NaN
        st[IK_BEST_ERR] = err
        for i in range(q.shape[0]):
            best[i] = q[i]
    return err


@nb.njit(nb.int64(F2, F1, F1, F1, F2, F1, F1, F1, F2), cache=True, nogil=True, boundscheck=False)
def position_ik_step(j_world, p, target, q, joints, best, par, st, scratch):
    """Judge ``q`` (kinematics just computed: ``j_world`` (6, n), handle position ``p``) against ``target``;
    keep it in ``best`` if it is the best so far; REACHED within tolerance, else take the step (module
    docstring) and return STEPPED, or STOPPED if the step is not finite."""
    n = q.shape[0]
    if _judge(p, target, q, best, st) < par[IK_TOL]:
        return REACHED
    jp, z, a = ik_scratch_views(scratch, n)
    e0, e1, e2 = target[0] - p[0], target[1] - p[1], target[2] - p[2]
    px, py, pz = p[0], p[1], p[2]
    k = par[IK_POSTURE_GAIN]
    for i in range(n):
        jp[0, i], jp[1, i], jp[2, i] = point_velocity_column(j_world, i, px, py, pz)
        z[i] = k * (joints[HOME, i] - q[i])
    rhs, y = a[:, 3], a[:, 4]
    rhs[0], rhs[1], rhs[2] = e0, e1, e2
    for r in range(3):
        s = 0.0
        for i in range(n):
            s += jp[r, i] * z[i]
        rhs[r] -= s
        for c in range(r + 1):
            s = 0.0
            for i in range(n):
                s += jp[r, i] * jp[c, i]
            a[r, c] = s
        a[r, r] += par[IK_DAMPING2]
    if not cholesky_solve(a, 3, rhs, y):
        return STOPPED
    s2 = 0.0
    for i in range(n):
        d = jp[0, i] * y[0] + jp[1, i] * y[1] + jp[2, i] * y[2] + z[i]
        z[i] = d  # the step, kept in z
        s2 += d * d
    step = math.sqrt(s2)
    if not step < math.inf:
        return STOPPED
    max_step = par[IK_MAX_STEP]
    scale = max_step / step if step > max_step else 1.0
    for i in range(n):
        v = q[i] + z[i] * scale
        lo, hi = joints[Q_MIN, i], joints[Q_MAX, i]
        q[i] = lo if v < lo else (hi if v > hi else v)
    return STEPPED


@nb.njit(nb.boolean(F2, F1, F1, F1, F2, F1, F1, F1, F2, F2), cache=True, nogil=True, boundscheck=False)
def position_ik_solve(chain, target, q_init, q, joints, best, par, st, scratch, kin):
    """Up to ``par[IK_ITERS]`` (>= 1) :func:`position_ik_step` steps from ``q_init`` clipped to the limits
    (iterated in ``q``), with ``chain``'s kinematics evaluated into ``kin`` (6, n + 4) before each. ``best``
    gets the best q found (the clipped start if nothing better; the home posture if the start is not finite,
    never NaN) and ``st`` its error. True when the error fell below the tolerance ``par[IK_TOL]``."""
    n = q.shape[0]
    for i in range(n):
        v = q_init[i]
        lo, hi = joints[Q_MIN, i], joints[Q_MAX, i]
        q[i] = lo if v < lo else (hi if v > hi else v)  # NaN stays NaN
    if not all_finite(q):
        for i in range(n):
            best[i] = joints[HOME, i]
        return False
    for i in range(n):
        best[i] = q[i]
    if not all_finite(target):
        return False
    j_world, p, rot = kinematics_views(kin, n)
    ok = False
    for _ in range(max(1, int(par[IK_ITERS]))):
        chain_kinematics(chain, q, j_world, p, rot)
        code = position_ik_step(j_world, p, target, q, joints, best, par, st, scratch)
        if code != STEPPED:
            ok = code == REACHED
            break
    if not ok and all_finite(q):
        # the last step may have been the best one
        chain_kinematics(chain, q, j_world, p, rot)
        ok = _judge(p, target, q, best, st) < par[IK_TOL]
    return ok


# --- arm-length extensions -------------------------------------------------------------------------------
@nb.njit(cache=True, nogil=True, inline="always")
def _place(length_m, k, r, child_t, lever, b):
    child_t[2] = k[r, EXT_CHILD_Z0] + length_m
    cs_z = k[r, EXT_SLIDER_Z0] + length_m
    lever[2] = k[r, EXT_PARENT_FRAC] * k[r, EXT_PARENT_COM_Z] + k[r, EXT_SLIDER_FRAC] * cs_z
    dz = cs_z - k[r, EXT_PARENT_COM_Z]
    mu_dz = k[r, EXT_MU] * dz
    b[0, 0] = k[r, EXT_IXX0] + mu_dz * dz
    b[1, 1] = k[r, EXT_IYY0] + mu_dz * dz
    b[0, 2] = b[2, 0] = k[r, EXT_IXZ0] - mu_dz * k[r, EXT_DX]
    b[1, 2] = b[2, 1] = k[r, EXT_IYZ0] - mu_dz * k[r, EXT_DY]


@nb.njit(nb.void(nb.float64, nb.float64, F2, F1, F1, F2, F1, F1, F2), cache=True, nogil=True,
         boundscheck=False)
def place_extensions(upper_m, forearm_m, k, child_t_u, lever_u, buf_u, child_t_f, lever_f, buf_f):
    """Upper-arm and forearm extensions to ``upper_m`` / ``forearm_m`` (m), in place (layouts above)."""
    _place(upper_m, k, UPPER_ARM, child_t_u, lever_u, buf_u)
    _place(forearm_m, k, FOREARM, child_t_f, lever_f, buf_f)
