"""The motor simulator's coupled tick, compiled: the motors' MIT law, the wearer's load, friction, end stops,
heating and the exo's forward dynamics for all substeps of one tick in one call.

The forward dynamics is Featherstone's articulated-body algorithm (ABA) on the exo model's serial chain of
revolute joints, read from the pinocchio model the master uses (:func:`chain_tables`: joint placements, axes,
spatial inertias, armature, gravity), so pinocchio stays the model and this is the same algorithm as
``pin.aba`` (the tests hold it to pinocchio's own result within rounding, 1e-9 relative). One call per tick
replaces four ``pin.aba`` calls and some eighty small numpy operations, each with an interpreter round trip;
the simulator is a stand-in for hardware, and its time is what the machine's other processes (the stations)
lose to it.

The tick (:func:`coupled_tick`) is, per substep of ``h = dt / substeps`` (semi-implicit Euler)::

    t_motor = clip(kp (p_des - p) + kd (v_des - v) + t_ff, -peak, peak) * on      (motor frame)
    tau = sign t_motor + k_op (q_int - q) - d_op (dq - dq_int) - b dq - c sign(dq)  (joint frame)
    ddq = ABA(q, dq, tau);  v = dq + h ddq;  a sliding joint whose speed would change sign sticks (v = 0);
    a stuck joint breaks away only when |v| > h c / I (static friction, implicit per joint inertia I)
    q = q + h v, held at the end stops;  temp += h (heat t_motor^2 - (temp - ambient) / tau_thermal)
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numba import njit

# explicit signatures: compiled (or loaded from numba's cache) when this module is imported, before the simulator
# answers a frame; a first compile inside a tick (seconds on a fresh machine) would outlast every reply timeout
_F1 = nb.types.Array(nb.float64, 1, "A")
_F2 = nb.types.Array(nb.float64, 2, "A")
_F3 = nb.types.Array(nb.float64, 3, "A")

#: rows of the per-joint parameter table :func:`coupled_tick` reads (``par[ROW, joint]``)
SIGN, ZERO_OFFSET, PEAK, VISCOUS, HEAT, COULOMB_PER_INERTIA, MOVING, LOW, HIGH, OP_K, OP_D, COULOMB = range(12)
PAR_ROWS = 12
#: rows of the command table (``cmd[ROW, joint]``, motor frame): the MIT frame's fields
P_DES, V_DES, KP, KD, T_FF = range(5)


def chain_tables(model) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The ABA's inputs from a pinocchio ``model`` whose joints 1..n form one serial chain of revolute joints.

    Returns ``(placement (n, 3, 4), axis (n, 3), inertia (n, 6, 6), armature (n,), gravity (3,))``: each
    joint's placement in its parent's frame (rotation | translation, m), its axis in its own frame, its body's
    spatial inertia in its frame (linear rows first, kg / kg m / kg m^2), the reflected rotor inertia
    (kg m^2) and the gravity vector (m/s^2, base frame). A model of another shape is a ValueError naming it.
    """
    import pinocchio as pin

    n = model.njoints - 1
    if list(model.parents)[1:] != list(range(n)):
        raise ValueError(f"the coupled tick needs a serial chain; joint parents are {list(model.parents)}")
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    placement = np.zeros((n, 3, 4))
    axis = np.zeros((n, 3))
    inertia = np.zeros((n, 6, 6))
    for i in range(n):
        s = np.array(data.joints[i + 1].S).reshape(6, -1)
        if s.shape[1] != 1 or np.abs(s[:3, 0]).max() > 1e-12 or abs(np.linalg.norm(s[3:, 0]) - 1.0) > 1e-9:
            raise ValueError(f"joint {model.names[i + 1]!r} is not a 1-DoF revolute joint; the coupled tick "
                             f"needs revolute joints only")
        axis[i] = s[3:, 0]
        pl = model.jointPlacements[i + 1]
        placement[i, :, :3] = pl.rotation
        placement[i, :, 3] = pl.translation
        inertia[i] = model.inertias[i + 1].matrix()
    return placement, axis, inertia, np.array(model.armature, dtype=float), np.array(model.gravity.linear)


def aba_work(n: int) -> np.ndarray:
    """The work array :func:`aba` needs for an ``n``-joint chain (one allocation, at set-up)."""
    return np.zeros((n, 6, 6 + 6 + 8))


@njit(nb.void(_F1, _F2), cache=True)
def _skew_into(x, out) -> None:
    out[0, 0], out[0, 1], out[0, 2] = 0.0, -x[2], x[1]
    out[1, 0], out[1, 1], out[1, 2] = x[2], 0.0, -x[0]
    out[2, 0], out[2, 1], out[2, 2] = -x[1], x[0], 0.0


@njit(nb.void(_F3, _F2, _F3, _F1, _F1, _F1, _F1, _F1, _F3, _F1), cache=True)
def aba(placement, axis, inertia, armature, gravity, q, dq, tau, work, out) -> None:
    """Joint accelerations ``out`` (n,), rad/s^2, of the serial chain at ``q``, ``dq`` under ``tau`` (N m).

    Featherstone's ABA with spatial vectors in each body's frame, linear part first (pinocchio's order):
    ``work[i, :, 0:6]`` is the motion transform parent -> body i, ``[6:12]`` the articulated inertia, and the
    columns 12..19 the vectors v, c, pA, U, a and scratch.
    """
    n = q.shape[0]
    rot = np.empty((3, 3))
    sk = np.empty((3, 3))
    rt = np.empty((3, 3))
    tmp = np.empty((6, 6))
    ia = np.empty((6, 6))
    D = np.empty(n)
    u = np.empty(n)
    # pass 1: transforms, velocities, bias accelerations and forces (root to tip)
    for i in range(n):
        X = work[i, :, 0:6]
        IA = work[i, :, 6:12]
        v = work[i, :, 12]
        c = work[i, :, 13]
        pA = work[i, :, 14]
        ax, ay, az = axis[i, 0], axis[i, 1], axis[i, 2]
        s, co = np.sin(q[i]), np.cos(q[i])
        k = 1.0 - co
        # Rodrigues: rotation about the joint's axis by q
        rot[0, 0], rot[0, 1], rot[0, 2] = co + k * ax * ax, k * ax * ay - s * az, k * ax * az + s * ay
        rot[1, 0], rot[1, 1], rot[1, 2] = k * ay * ax + s * az, co + k * ay * ay, k * ay * az - s * ax
        rot[2, 0], rot[2, 1], rot[2, 2] = k * az * ax - s * ay, k * az * ay + s * ax, co + k * az * az
        # R = placement R . rot; the motion transform parent -> body is [[R^T, -R^T [p]x], [0, R^T]]
        for r in range(3):
            for col in range(3):
                acc = 0.0
                for m in range(3):
                    acc += placement[i, r, m] * rot[m, col]
                rt[col, r] = acc  # R transposed
        _skew_into(placement[i, :, 3], sk)
        for r in range(6):
            for col in range(6):
                X[r, col] = 0.0
        for r in range(3):
            for col in range(3):
                X[r, col] = rt[r, col]
                X[r + 3, col + 3] = rt[r, col]
                acc = 0.0
                for m in range(3):
                    acc += rt[r, m] * sk[m, col]
                X[r, col + 3] = -acc
        # v = X v_parent + S dq (S = (0, axis))
        for r in range(6):
            acc = 0.0
            if i > 0:
                vp = work[i - 1, :, 12]
                for col in range(6):
                    acc += X[r, col] * vp[col]
            v[r] = acc
        v[3] += ax * dq[i]
        v[4] += ay * dq[i]
        v[5] += az * dq[i]
        # c = v x (S dq): the motion cross product (lin = w x vJ_lin + v_lin x vJ_ang, ang = w x vJ_ang)
        jx, jy, jz = ax * dq[i], ay * dq[i], az * dq[i]
        c[0] = v[1] * jz - v[2] * jy
        c[1] = v[2] * jx - v[0] * jz
        c[2] = v[0] * jy - v[1] * jx
        c[3] = v[4] * jz - v[5] * jy
        c[4] = v[5] * jx - v[3] * jz
        c[5] = v[3] * jy - v[4] * jx
        # IA = I; pA = v x* (I v): the force cross product (lin = w x f_lin, ang = w x f_ang + v_lin x f_lin)
        f = work[i, :, 19]
        for r in range(6):
            acc = 0.0
            for col in range(6):
                IA[r, col] = inertia[i, r, col]
                acc += inertia[i, r, col] * v[col]
            f[r] = acc
        pA[0] = v[4] * f[2] - v[5] * f[1]
        pA[1] = v[5] * f[0] - v[3] * f[2]
        pA[2] = v[3] * f[1] - v[4] * f[0]
        pA[3] = v[4] * f[5] - v[5] * f[4] + v[1] * f[2] - v[2] * f[1]
        pA[4] = v[5] * f[3] - v[3] * f[5] + v[2] * f[0] - v[0] * f[2]
        pA[5] = v[3] * f[4] - v[4] * f[3] + v[0] * f[1] - v[1] * f[0]
    # pass 2: articulated inertias and bias forces (tip to root)
    for i in range(n - 1, -1, -1):
        X = work[i, :, 0:6]
        IA = work[i, :, 6:12]
        c = work[i, :, 13]
        pA = work[i, :, 14]
        U = work[i, :, 15]
        ax, ay, az = axis[i, 0], axis[i, 1], axis[i, 2]
        for r in range(6):
            U[r] = IA[r, 3] * ax + IA[r, 4] * ay + IA[r, 5] * az
        D[i] = U[3] * ax + U[4] * ay + U[5] * az + armature[i]
        u[i] = tau[i] - (pA[3] * ax + pA[4] * ay + pA[5] * az)
        if i == 0:
            continue
        inv_d = 1.0 / D[i]
        # Ia = IA - U U^T / D;  pa = pA + Ia c + U u / D
        for r in range(6):
            for col in range(6):
                ia[r, col] = IA[r, col] - U[r] * U[col] * inv_d
        pa = work[i, :, 19]
        for r in range(6):
            acc = pA[r] + U[r] * u[i] * inv_d
            for col in range(6):
                acc += ia[r, col] * c[col]
            pa[r] = acc
        # parent: IA += X^T Ia X, pA += X^T pa
        IAp = work[i - 1, :, 6:12]
        pAp = work[i - 1, :, 14]
        for r in range(6):
            for col in range(6):
                acc = 0.0
                for m in range(6):
                    acc += ia[r, m] * X[m, col]
                tmp[r, col] = acc
        for r in range(6):
            for col in range(6):
                acc = 0.0
                for m in range(6):
                    acc += X[m, r] * tmp[m, col]
                IAp[r, col] += acc
            acc = 0.0
            for m in range(6):
                acc += X[m, r] * pa[m]
            pAp[r] += acc
    # pass 3: accelerations (root to tip); the base accelerates at -gravity
    for i in range(n):
        X = work[i, :, 0:6]
        c = work[i, :, 13]
        U = work[i, :, 15]
        a = work[i, :, 16]
        for r in range(6):
            acc = c[r]
            if i == 0:
                for col in range(3):
                    acc -= X[r, col] * gravity[col]
            else:
                ap = work[i - 1, :, 16]
                for col in range(6):
                    acc += X[r, col] * ap[col]
            a[r] = acc
        qdd = u[i]
        for r in range(6):
            qdd -= U[r] * a[r]
        qdd /= D[i]
        out[i] = qdd
        a[3] += axis[i, 0] * qdd
        a[4] += axis[i, 1] * qdd
        a[5] += axis[i, 2] * qdd


@njit(nb.void(_F3, _F2, _F3, _F1, _F1, _F3, _F2, _F2, _F1, _F1, _F1, _F1, nb.boolean, nb.float64, nb.int64,
              nb.float64, nb.float64, _F1, _F1, _F1, _F1, _F1, _F1), cache=True)
def coupled_tick(placement, axis, inertia, armature, gravity, work, par, cmd, on, zshift, q_int, dq_int,
                 has_load, dt, substeps, ambient_c, thermal_tau_s, q, dq, temp_c, t_motor, tau, ddq) -> None:
    """Advance ``q``, ``dq`` (rad, rad/s) and ``temp_c`` one tick of ``dt`` s in ``substeps`` substeps, in place.

    ``par`` (:data:`PAR_ROWS`, n): per-joint constants (rows :data:`SIGN` .. :data:`OP_D`); ``cmd`` (5, n): the
    motors' MIT commands (rows :data:`P_DES` .. :data:`T_FF`, motor frame); ``on`` (n,): 1 where the motor
    produces torque; ``zshift`` (n,): each motor's set-zero shift, rad; ``q_int``, ``dq_int``: the wearer's
    intended posture and its speed (used when ``has_load``). ``t_motor`` gets the last substep's motor torque
    (N m, motor frame); ``tau`` and ``ddq`` are work arrays (n,).
    """
    n = q.shape[0]
    h = dt / substeps
    for _ in range(substeps):
        for i in range(n):
            sign = par[SIGN, i]
            t = cmd[KP, i] * (cmd[P_DES, i] - (sign * (q[i] - par[ZERO_OFFSET, i]) - zshift[i]))
            t += cmd[KD, i] * (cmd[V_DES, i] - sign * dq[i]) + cmd[T_FF, i]
            peak = par[PEAK, i]
            t = min(max(t, -peak), peak) * on[i]
            t_motor[i] = t
            f = sign * t
            if has_load:  # the operator's arm: a spring-damper toward the intended posture
                f += par[OP_K, i] * (q_int[i] - q[i]) - par[OP_D, i] * (dq[i] - dq_int[i])
            tau[i] = f - par[VISCOUS, i] * dq[i]
            if dq[i] > 0.0:  # sliding: Coulomb friction is a joint torque (what a sweep at speed measures)
                tau[i] -= par[COULOMB, i]
            elif dq[i] < 0.0:
                tau[i] += par[COULOMB, i]
            temp_c[i] += h * (par[HEAT, i] * t * t - (temp_c[i] - ambient_c) / thermal_tau_s)
        aba(placement, axis, inertia, armature, gravity, q, dq, tau, work, ddq)
        for i in range(n):
            v = dq[i] + h * ddq[i]
            if dq[i] != 0.0:
                if v * dq[i] <= 0.0:  # the sliding friction stopped the joint within the substep: it sticks
                    v = 0.0
            else:  # stuck: breaks away only if the rest of the torque beats the friction (implicit, per inertia)
                imp = h * par[COULOMB_PER_INERTIA, i]
                if abs(v) <= imp:
                    v = 0.0
                else:
                    v -= imp if v > 0.0 else -imp
            v *= par[MOVING, i]  # a joint without a motor (absent) stays where it is
            qi = q[i] + h * v
            if qi < par[LOW, i]:  # mechanical end stops
                qi = par[LOW, i]
                v = max(v, 0.0)
            elif qi > par[HIGH, i]:
                qi = par[HIGH, i]
                v = min(v, 0.0)
            q[i] = qi
            dq[i] = v
