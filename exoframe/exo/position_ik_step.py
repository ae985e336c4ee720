"""One step of the exoskeleton's position IK with posture regularisation, compiled (numba).

:meth:`exoframe.exo.model.ExoModel.ik_position` (the simulated operator's arm follows the figure-eight
through it, every tick) runs :func:`position_ik_solve`: the exo's compiled chain
(:mod:`exoframe.kinematics.compiled_chain`) alternating with this step:

    e  = p* - p                                   (handle position error, m)
    z  = k (q_home - q)                           (posture pull)
    dq = J^T (J J^T + lambda^2 I)^-1 (e - J z) + z
       = J+ e + (I - J+ J) z                      (the posture term in the task's damped null space)

with J the handle's positional LOCAL_WORLD_ALIGNED Jacobian (from pinocchio's ``data.J``), the step norm
capped and q clipped to the joint limits. ``par`` (4,) = [lambda^2, k, max_step (rad), tol (m)]; ``st`` (1,)
= the best error so far (its q is kept in ``best``); ``jp`` (3, n), ``z`` (n,), ``a`` (3, 5) are scratch.
"""

from __future__ import annotations

import math

import numba as nb

from exoframe._kernels.common import F1, F2, all_finite, cholesky_solve, point_velocity_column
from exoframe.kinematics.compiled_chain import chain_kinematics, kinematics_views
from exoframe.kinematics.newton_step import REACHED, STEPPED, STOPPED


@nb.njit(cache=True, nogil=True, inline="always")
def _judge(p, target, q, best, st):
    """The handle's position error (m) at ``q``; ``q`` is kept in ``best`` (and its error in ``st[0]``)
    if it is the best so far."""
    e0, e1, e2 = target[0] - p[0], target[1] - p[1], target[2] - p[2]
    err = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    if err < st[0]:  # False for NaN
        st[0] = err
        for i in range(q.shape[0]):
            best[i] = q[i]
    return err


@nb.njit(nb.int64(F2, F1, F1, F1, F1, F1, F1, F1, F1, F1, F2, F1, F2), cache=True, nogil=True,
         boundscheck=False)
def position_ik_step(j_world, p, target, q, q_home, q_min, q_max, best, par, st, jp, z, a):
    """Judge ``q`` (kinematics just computed: ``j_world`` (6, n), handle position ``p``) against ``target``;
    keep it in ``best`` if it is the best so far; REACHED within tolerance, else take the step (module
    docstring) and return STEPPED, or STOPPED if the step is not finite."""
    n = q.shape[0]
    if _judge(p, target, q, best, st) < par[3]:
        return REACHED
    e0, e1, e2 = target[0] - p[0], target[1] - p[1], target[2] - p[2]
    px, py, pz = p[0], p[1], p[2]
    k = par[1]
    for i in range(n):
        jp[0, i], jp[1, i], jp[2, i] = point_velocity_column(j_world, i, px, py, pz)
        z[i] = k * (q_home[i] - q[i])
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
        a[r, r] += par[0]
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
    scale = par[2] / step if step > par[2] else 1.0
    for i in range(n):
        v = q[i] + z[i] * scale
        q[i] = q_min[i] if v < q_min[i] else (q_max[i] if v > q_max[i] else v)
    return STEPPED


@nb.njit(nb.boolean(F2, F1, F1, F1, F1, F1, F1, F1, F1, F1, F2, F1, F2, F2, nb.int64), cache=True, nogil=True,
         boundscheck=False)
def position_ik_solve(chain, target, q_init, q, q_home, q_min, q_max, best, par, st, jp, z, a, kin, iters):
    """Up to ``iters`` (>= 1) :func:`position_ik_step` steps from ``q_init`` clipped to the limits (iterated in
    ``q``), with ``chain``'s kinematics evaluated into ``kin`` (6, n + 4) before each. ``best`` gets the best
    q found (the clipped start if nothing better; ``q_home`` if the start is not finite, never NaN) and
    ``st[0]`` its error. True when the error fell below the tolerance ``par[3]``."""
    n = q.shape[0]
    for i in range(n):
        v = q_init[i]
        q[i] = q_min[i] if v < q_min[i] else (q_max[i] if v > q_max[i] else v)  # NaN stays NaN
    if not all_finite(q):
        for i in range(n):
            best[i] = q_home[i]
        return False
    for i in range(n):
        best[i] = q[i]
    if not all_finite(target):
        return False
    j_world, p, rot = kinematics_views(kin, n)
    ok = False
    for _ in range(max(1, iters)):
        chain_kinematics(chain, q, j_world, p, rot)
        code = position_ik_step(j_world, p, target, q, q_home, q_min, q_max, best, par, st, jp, z, a)
        if code != STEPPED:
            ok = code == REACHED
            break
    if not ok and all_finite(q):
        # the last step may have been the best one
        chain_kinematics(chain, q, j_world, p, rot)
        ok = _judge(p, target, q, best, st) < par[3]
    return ok
