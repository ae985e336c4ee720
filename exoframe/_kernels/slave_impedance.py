"""The compiled Cartesian impedance tick that :mod:`exoframe.slave_control.impedance` serves.

Every pass has one explicit signature (see :mod:`exoframe._kernels.common`) and works only in the arrays it
is given: nothing is allocated per tick.
"""

from __future__ import annotations

import math

import numba as nb

from exoframe._kernels.common import F1, F2, cholesky_solve

#: status bits of :func:`impedance_tick`
STATUS_OK = 0
STATUS_RATE_LIMITED = 1
STATUS_TORQUE_LIMITED = 2
STATUS_NONFINITE = 4
STATUS_SINGULAR = 8


@nb.njit(nb.void(F1, F1, F1, F1, F1), cache=True, nogil=True, boundscheck=False)
def pose_error_into(ee_pos, ee_quat, target_pos, target_quat, out):
    """``out`` (6,) = [target_pos - ee_pos; log(q_target q_ee^-1)] in the base frame: m and a rotation vector
    (rad), the rotation that takes the end-effector's orientation onto the target's, the shortest way round."""
    for i in range(3):
        out[i] = target_pos[i] - ee_pos[i]
    # q_e = q_t * conj(q_c), quaternions x, y, z, w (Hamilton product)
    tx, ty, tz, tw = target_quat[0], target_quat[1], target_quat[2], target_quat[3]
    cx, cy, cz, cw = -ee_quat[0], -ee_quat[1], -ee_quat[2], ee_quat[3]
    ex = tw * cx + tx * cw + ty * cz - tz * cy
    ey = tw * cy - tx * cz + ty * cw + tz * cx
    ez = tw * cz + tx * cy - ty * cx + tz * cw
    ew = tw * cw - tx * cx - ty * cy - tz * cz
    nq = math.sqrt(ex * ex + ey * ey + ez * ez + ew * ew)
    if ew < 0.0:  # q and -q are one rotation: the one with w >= 0 has the angle <= pi
        nq = -nq
    ex, ey, ez, ew = ex / nq, ey / nq, ez / nq, ew / nq
    s = math.sqrt(ex * ex + ey * ey + ez * ez)
    k = 2.0 / ew if s < 1e-12 else 2.0 * math.atan2(s, ew) / s  # small angle: the limit of 2 atan2(s, w) / s
    out[3] = k * ex
    out[4] = k * ey
    out[5] = k * ez


@nb.njit(cache=True, nogil=True, boundscheck=False)
def _project_damped(jac, damping2, a, tau0, y, out):
    """``out`` = tau0 - J^T (J J^T + damping2 I)^-1 J tau0 (``a`` (6, 6), ``y`` (6,): scratch), through the
    shared :func:`~exoframe._kernels.common.cholesky_solve`; False if J J^T + damping2 I is not factorable."""
    n = jac.shape[1]
    for i in range(6):  # the lower triangle of J J^T + damping2 I, and y = J tau0
        for j in range(i + 1):
            s = damping2 if i == j else 0.0
            for k in range(n):
                s += jac[i, k] * jac[j, k]
            a[i, j] = s
        s = 0.0
        for k in range(n):
            s += jac[i, k] * tau0[k]
        y[i] = s
    if not cholesky_solve(a, 6, y, y):  # in place: each b[i] is read before y[i] is written
        return False
    for r in range(n):
        s = 0.0
        for i in range(6):
            s += jac[i, r] * y[i]
        out[r] = tau0[r] - s
    return True


@nb.njit(nb.boolean(F2, nb.float64, F1, F2, F1, F1), cache=True, nogil=True, boundscheck=False)
def nullspace_project_into(jac, damping2, tau0, work66, work6, out):
    """``out`` (n,) = (I - J^T (J J^T + damping2 I)^-1 J) tau0 for ``jac`` (6, n): the part of the torque
    ``tau0`` that produces no end-effector force (Franka's ``I - J^T J^T#`` with a damped pseudo-inverse, so it
    stays bounded near singularities). ``work66`` (6, 6), ``work6`` (6,): scratch. False: not factorable."""
    return _project_damped(jac, damping2, work66, tau0, work6, out)


@nb.njit(nb.int64(F1, F1, F1, nb.float64, F1), cache=True, nogil=True, boundscheck=False)
def limit_torque_into(tau_prev, tau_max, dtau_max, dt, tau):
    """Clamp ``tau`` (n,) in place: first to ``tau_prev +- dtau_max dt`` (N m/s x s), then to ``+-tau_max``;
    returns the status bits (rate limited, torque limited)."""
    st = 0
    for i in range(tau.shape[0]):
        step = dtau_max[i] * dt
        lo, hi = tau_prev[i] - step, tau_prev[i] + step
        t = tau[i]
        if t > hi:
            t = hi
            st |= STATUS_RATE_LIMITED
        elif t < lo:
            t = lo
            st |= STATUS_RATE_LIMITED
        if t > tau_max[i]:
            t = tau_max[i]
            st |= STATUS_TORQUE_LIMITED
        elif t < -tau_max[i]:
            t = -tau_max[i]
            st |= STATUS_TORQUE_LIMITED
        tau[i] = t
    return st


@nb.njit(cache=True, nogil=True, boundscheck=False)
def _finite(a):
    for i in range(a.shape[0]):
        if not math.isfinite(a[i]):
            return False
    return True


@nb.njit(nb.int64(F1, F1, F1, F1, F1, F1, F1, F2, F1, F1, F1, F1, F1, F1, F1, F2, F1, F1, F1),
         cache=True, nogil=True, boundscheck=False)
def impedance_tick(q, dq, ee_pos, ee_quat, target_pos, target_quat, q_posture, jac, bias, dq_target, par,
                   tau_max, dtau_max, tau_prev, e6, work66, work6, work_n, out):
    """One Cartesian impedance tick into ``out`` (n,), N m; returns status bits.

    tau = J^T (K e + D J (dq_target - dq)) + N (k_ns (q_posture - q) - d_ns dq) + bias, then torque-rate and
    torque clamps (``dq_target`` zero: Franka's example law, damping on the measured velocity).
    ``par`` = [K (6,), D (6,), k_ns, d_ns, damping2, dt] (19 arguments at most: the entry's argument tuple then
    comes from CPython's free list, not the heap). ``tau_prev`` (n,) is the last command and is updated. A
    non-finite input repeats the last command (STATUS_NONFINITE).
    """
    n = q.shape[0]
    ok = (_finite(q) and _finite(dq) and _finite(dq_target) and _finite(ee_pos) and _finite(ee_quat)
          and _finite(target_pos) and _finite(target_quat) and _finite(q_posture) and _finite(bias))
    for i in range(6):
        for k in range(n):
            if not math.isfinite(jac[i, k]):
                ok = False
    if not ok:
        for i in range(n):
            out[i] = tau_prev[i]
        return STATUS_NONFINITE
    st = 0
    pose_error_into(ee_pos, ee_quat, target_pos, target_quat, e6)
    for i in range(6):  # task wrench K e + D J (dq_target - dq), into e6
        v = 0.0
        for k in range(n):
            v += jac[i, k] * (dq_target[k] - dq[k])
        e6[i] = par[i] * e6[i] + par[6 + i] * v
    k_ns, d_ns, damping2, dt = par[12], par[13], par[14], par[15]
    for k in range(n):
        work_n[k] = k_ns * (q_posture[k] - q[k]) - d_ns * dq[k]
    # no usable projector: drop the posture torque rather than let it act on the task
    if not _project_damped(jac, damping2, work66, work_n, work6, out):
        st |= STATUS_SINGULAR
        for k in range(n):
            out[k] = 0.0
    for k in range(n):
        s = 0.0
        for i in range(6):
            s += jac[i, k] * e6[i]
        out[k] += s + bias[k]
    st |= limit_torque_into(tau_prev, tau_max, dtau_max, dt, out)
    for k in range(n):
        tau_prev[k] = out[k]
    return st
