"""The compiled (numba) passes of :mod:`exoframe.kinematics.newton`: one damped Newton-Raphson IK iteration,
and a whole warm-started solve on the compiled chain.

The kinematics come from pinocchio (``computeJointJacobians`` + ``updateFramePlacement``) or, inside
:func:`newton_solve_chain`, from the compiled chain read from the same model; :func:`newton_step` does
everything between two kinematics evaluations: the pose error, the end-effector Jacobian, the convergence test,
the best-iterate bookkeeping and the damped least-squares step

    e  = [p* - p ; log3(R* R^T)]                        (base frame, m and rad)
    dq = J^T (J J^T + lambda^2 I)^-1 e                  (J: LOCAL_WORLD_ALIGNED, from data.J)

clipped to a maximum step norm and projected onto the joint limits. Far from the target (cost above
``weight_above``) the rows are weighted (orientation rows by ``rot_weight`` m/rad) to set the
position/orientation compromise; close to it both errors vanish together and the plain step is taken.

Layouts (the names are module constants, compile-time constants to numba):

* ``par`` (:data:`PAR_SIZE`,): ``DAMPING2`` lambda^2, ``MAX_STEP`` (rad), ``ROT_WEIGHT`` (m/rad),
  ``WEIGHT_ABOVE`` (cost), ``TOL_M``, ``TOL_RAD``, ``ORIENTATION`` (1/0), ``MAX_ITER`` (a count, as a float);
* ``joints`` (4, n) rows ``Q_MIN``, ``Q_MAX`` (the limits, rad), ``Q`` (the iterate), ``Q_BEST`` (the best
  iterate so far; NaN until an iterate with a finite cost is found), the last two read and written;
* ``st`` (:data:`ST_SIZE`,), written: ``BEST_COST``, ``BEST_M``, ``BEST_RAD`` (the best iterate's cost and
  errors), ``STEP_NORM`` (the last step's norm, rad), ``ITERATIONS`` (steps taken by a whole solve);
* ``scratch`` (6, n + 8): work space (:func:`scratch_views`).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numba.extending import register_jitable

from exoframe._kernels.chain import chain_kinematics, kinematics_views
from exoframe._kernels.common import F1, F2, cholesky_solve, point_velocity_column

#: :func:`newton_step` results
REACHED, STEPPED, STOPPED = 0, 1, 2
#: ``par`` entries
DAMPING2, MAX_STEP, ROT_WEIGHT, WEIGHT_ABOVE, TOL_M, TOL_RAD, ORIENTATION, MAX_ITER = range(8)
PAR_SIZE = 8
#: ``joints`` rows
Q_MIN, Q_MAX, Q, Q_BEST = range(4)
#: ``st`` entries
BEST_COST, BEST_M, BEST_RAD, STEP_NORM, ITERATIONS = range(5)
ST_SIZE = 5


def newton_scratch(n: int) -> np.ndarray:
    """The work array (6, n + 8) of :func:`newton_step` (:func:`scratch_views`)."""
    return np.zeros((6, n + 8))


@register_jitable
def scratch_views(scratch, n):
    """(``jl`` (6, n): the weighted LOCAL_WORLD_ALIGNED Jacobian, then the step in row 0; ``work`` (6, 8):
    the normal matrix, the error in column 6 and the solution in column 7) of ``scratch``."""
    return scratch[:, :n], scratch[:, n:n + 8]


@nb.njit(nb.void(F2, F1), cache=True, nogil=True)
def log3(rot, out):
    """``out`` (3,) = the rotation vector (axis x angle, rad) of rotation matrix ``rot`` (3, 3), angle in [0, pi]."""
    r00, r11, r22 = rot[0, 0], rot[1, 1], rot[2, 2]
    c = 0.5 * (r00 + r11 + r22 - 1.0)
    c = 1.0 if c > 1.0 else (-1.0 if c < -1.0 else c)
    theta = math.acos(c)
    vx, vy, vz = rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]  # 2 sin(theta) n
    if theta < 1e-4:
        k = 0.5 * (1.0 + theta * theta / 6.0)  # theta / (2 sin theta), series
        out[0], out[1], out[2] = k * vx, k * vy, k * vz
        return
    if theta < math.pi - 1e-3:
        k = theta / (2.0 * math.sin(theta))
        out[0], out[1], out[2] = k * vx, k * vy, k * vz
        return
    # near pi, sin(theta) loses the axis: read it from the symmetric part R + R^T = 2 (1 - c) n n^T + 2c I
    d = 1.0 - c
    if r00 >= r11 and r00 >= r22:
        nx = math.sqrt(max((r00 - c) / d, 0.0))
        ny = (rot[0, 1] + rot[1, 0]) / (2.0 * d * nx)
        nz = (rot[0, 2] + rot[2, 0]) / (2.0 * d * nx)
    elif r11 >= r22:
        ny = math.sqrt(max((r11 - c) / d, 0.0))
        nx = (rot[0, 1] + rot[1, 0]) / (2.0 * d * ny)
        nz = (rot[1, 2] + rot[2, 1]) / (2.0 * d * ny)
    else:
        nz = math.sqrt(max((r22 - c) / d, 0.0))
        nx = (rot[0, 2] + rot[2, 0]) / (2.0 * d * nz)
        ny = (rot[1, 2] + rot[2, 1]) / (2.0 * d * nz)
    if nx * vx + ny * vy + nz * vz < 0.0:  # the antisymmetric part still tells the sign
        nx, ny, nz = -nx, -ny, -nz
    s = theta / math.sqrt(nx * nx + ny * ny + nz * nz)
    out[0], out[1], out[2] = s * nx, s * ny, s * nz


@nb.njit(nb.void(F1, F2, F1), cache=True, nogil=True, boundscheck=False)
def warm_start(q_init, joints, st):
    """Start a solve: ``joints[Q]`` = ``q_init`` clipped to the limits (mid-range if any entry is NaN or
    infinite) and the best-iterate record cleared: ``st``'s costs to inf and ``joints[Q_BEST]`` to NaN, so a
    solve whose every cost is NaN (a NaN target) returns NaN, never an earlier solve's or the initial values."""
    n = joints.shape[1]
    finite = True
    for j in range(n):
        v = q_init[j]
        if not math.isfinite(v):
            finite = False
        lo, hi = joints[Q_MIN, j], joints[Q_MAX, j]
        joints[Q, j] = lo if v < lo else (hi if v > hi else v)
    if not finite:
        for j in range(n):
            joints[Q, j] = 0.5 * (joints[Q_MIN, j] + joints[Q_MAX, j])
    st[BEST_COST] = st[BEST_M] = st[BEST_RAD] = math.inf
    for j in range(n):
        joints[Q_BEST, j] = math.nan


@nb.njit(nb.int64(F2, F1, F2, F1, F2, F2, F1, F1, F2, nb.boolean), cache=True, nogil=True, boundscheck=False)
def newton_step(j_world, p, rot, p_t, rot_t, joints, par, st, scratch, may_step):
    """One iteration at the kinematics just computed for ``joints[Q]`` (see the module docstring).

    ``j_world`` (6, n): pinocchio's ``data.J``; ``p``, ``rot``: the end-effector placement; ``p_t``,
    ``rot_t``: the target (same frame). Keeps the iterate in ``joints[Q_BEST]`` if it is the best so far.
    Returns REACHED (within tolerance), STEPPED (the iterate moved; recompute the kinematics and call
    again) or STOPPED (``may_step`` False -- the iteration cap -- or a non-finite step).
    """
    n = joints.shape[1]
    jl, work = scratch_views(scratch, n)
    orient = par[ORIENTATION] != 0.0
    r = 6 if orient else 3
    # error in the base frame: position, and the rotation taking R to R*
    e = work[:, 6]
    e[0], e[1], e[2] = p_t[0] - p[0], p_t[1] - p[1], p_t[2] - p[2]
    err_m = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    err_rad = 0.0
    if orient:
        a = work  # R* R^T into the first 3x3 block (scratch, overwritten by the normal matrix below)
        for i in range(3):
            for k in range(3):
                a[i, k] = rot_t[i, 0] * rot[k, 0] + rot_t[i, 1] * rot[k, 1] + rot_t[i, 2] * rot[k, 2]
        log3(a[:3, :3], e[3:6])
        err_rad = math.sqrt(e[3] * e[3] + e[4] * e[4] + e[5] * e[5])
    cost = err_m + par[ROT_WEIGHT] * err_rad
    if cost < st[BEST_COST]:  # False for NaN: a NaN iterate is never kept
        st[BEST_COST], st[BEST_M], st[BEST_RAD] = cost, err_m, err_rad
        for i in range(n):
            joints[Q_BEST, i] = joints[Q, i]
    if err_m <= par[TOL_M] and err_rad <= par[TOL_RAD]:
        return REACHED
    if not may_step:
        return STOPPED
    # LOCAL_WORLD_ALIGNED Jacobian at the end-effector: linear rows shifted from the world origin to p
    px, py, pz = p[0], p[1], p[2]
    weighted = orient and cost > par[WEIGHT_ABOVE]
    wr = par[ROT_WEIGHT] if weighted else 1.0
    for i in range(n):
        jl[0, i], jl[1, i], jl[2, i] = point_velocity_column(j_world, i, px, py, pz)
        jl[3, i], jl[4, i], jl[5, i] = j_world[3, i] * wr, j_world[4, i] * wr, j_world[5, i] * wr
    if weighted:
        e[3] *= wr
        e[4] *= wr
        e[5] *= wr
    # (J J^T + lambda^2 I) y = e, dq = J^T y
    a = work
    lam2 = par[DAMPING2]
    for i in range(r):
        for k in range(i + 1):
            s = 0.0
            for j in range(n):
                s += jl[i, j] * jl[k, j]
            a[i, k] = s
        a[i, i] += lam2
    y = work[:, 7]
    if not cholesky_solve(a, r, e, y):
        return STOPPED
    s2 = 0.0
    for j in range(n):
        d = 0.0
        for i in range(r):
            d += jl[i, j] * y[i]
        jl[0, j] = d  # the step, kept in row 0 (the Jacobian is no longer needed)
        s2 += d * d
    step = math.sqrt(s2)
    st[STEP_NORM] = step
    if not step < math.inf:
        return STOPPED
    max_step = par[MAX_STEP]
    k = max_step / step if step > max_step else 1.0
    for j in range(n):
        v = joints[Q, j] + jl[0, j] * k
        lo, hi = joints[Q_MIN, j], joints[Q_MAX, j]
        joints[Q, j] = lo if v < lo else (hi if v > hi else v)
    return STEPPED


@nb.njit(nb.int64(F2, F1, F2, F1, F2, F1, F1, F2, F2), cache=True, nogil=True, boundscheck=False)
def newton_solve_chain(chain, p_t, rot_t, q_init, joints, par, st, kin, scratch):
    """A whole solve in one call: :func:`warm_start`, then :func:`newton_step` at the kinematics of the
    compiled chain (:func:`exoframe._kernels.chain.chain_kinematics`) until it reaches the target, stops,
    or has taken ``par[MAX_ITER]`` steps. Returns the last step's result; ``st[ITERATIONS]`` gets the number
    of steps taken. ``kin`` (:func:`~exoframe.kinematics.chain.kinematics_work`) and ``scratch``
    (:func:`newton_scratch`) are work arrays."""
    n = joints.shape[1]
    jw, p, rot = kinematics_views(kin, n)
    q = joints[Q]
    max_iter = int(par[MAX_ITER])
    warm_start(q_init, joints, st)
    it = 0
    while True:
        chain_kinematics(chain, q, jw, p, rot)
        code = newton_step(jw, p, rot, p_t, rot_t, joints, par, st, scratch, it < max_iter)
        if code != STEPPED:
            break
        it += 1
    st[ITERATIONS] = it
    return code
