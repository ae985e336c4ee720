"""The compiled (numba) per-tick passes that :mod:`exoframe.control.passivity` serves: the two ports of the
time-domain passivity layer (observer + controller), one call per station per tick.

State arrays (float64, preallocated by the caller) with the named indices below; energies are cumulative
since the station started, J.
"""

from __future__ import annotations

import math

import numba as nb

from exoframe._kernels.common import F1, F2, U1

# master port state
M_E_IN = 0  # energy the operator put into the channel (pushing against the feedback), J
M_E_OUT = 1  # energy the feedback delivered to the operator, J
M_W = 2  # the master observer after the controller: E_in,S(k - d) - E_out,S(k - d) + E_in,M(k) - E_out,M(k), J
M_SIGMA = 3  # the scale the controller put on this tick's feedback torque (1: untouched)
M_DISS = 4  # energy the controller removed so far, J
M_POWER = 5  # this tick's port power after the controller, W (> 0: into the operator)
M_SIZE = 6

# slave port state
S_E_IN = 0  # energy the environment put into the channel (lambda F . v_ref > 0), J
S_E_OUT = 1  # energy the channel delivered to the environment, J
S_W = 2  # the slave observer after the controller: E_in,M(k - d) - E_out,S(k), J
S_BETA = 3  # the admittance the controller added this tick, m/(N s) (0: untouched)
S_DISS = 4  # energy the controller removed so far, J
S_POWER = 5  # this tick's port power after the controller, W (> 0: into the channel)
S_OFF = 6  # 6, 7, 8: the reference's accumulated offset (master frame), m
S_PREV = 9  # 9, 10, 11: last tick's (offset) reference, m
S_PRIMED = 12  # 1 once S_PREV holds a reference
S_D = 13  # 13, 14, 15: the bounce governor's offset on the reference this tick (master frame), m
S_N = 16  # 16, 17, 18: the contact normal's estimate (unit, out of the surface: friction-free force dir., master frame)
S_TFLY = 19  # time since the last contact ended, s (-1: no contact yet; 0 while in contact)
S_EE = 20  # 20, 21, 22: last tick's slave end-effector position (slave frame), m
S_VN = 23  # the slave's velocity along S_N, in master units (m/s)
S_VOUT = 24  # the slave's speed out of the surface as the last contact ended (its rebound), master units, m/s
S_SIZE = 25
SQRT_HALF = math.sqrt(0.5)
#: below this slave speed (master units) the slip direction is not taken from the velocity, m/s (the governor's
#: offset per unit speed is tau_d: 0.1 mm at 0.1 s)
V_FLOOR_M_S = 1e-3


@nb.njit(nb.void(F1, F1, U1, nb.float64, nb.float64, nb.boolean, F1), cache=True, nogil=True, boundscheck=False)
def master_port(tau, gravity, dq, e_net_remote, dt, act, st):
    """Master port, one tick: the feedback torque ``tau - gravity`` (N m) against the joint speed ``dq`` (rad/s).

    Power into the operator ``P = (tau - G) . dq``. The observer is the two-port's energy as the master sees
    it, ``W = e_net_remote + E_in - E_out`` (``e_net_remote``: the slave port's net energy in, ``E_in,S - E_out,S``,
    as last received). When ``P > 0`` would take ``W`` below zero this tick, the feedback torque is scaled by
    ``sigma = max(W, 0) / (P dt)`` (in place in ``tau``, gravity untouched): the output is cut by exactly the
    excess, never more. ``P <= 0`` (the operator pushing against the feedback) is energy in. ``act`` False:
    observe only (nothing is scaled; ``W`` may go negative)."""
    p = 0.0
    for i in range(tau.shape[0]):
        p += (tau[i] - gravity[i]) * dq[i]
    sigma = 1.0
    if not math.isfinite(p):  # a non-finite torque is the station's fault; the energies stay finite
        p = 0.0
    if p > 0.0:
        avail = max(e_net_remote, 0.0) - st[M_E_OUT]
        if avail < 0.0:
            avail = 0.0
        e = p * dt
        if act and e > avail:
            sigma = avail / e
            for i in range(tau.shape[0]):
                tau[i] = gravity[i] + sigma * (tau[i] - gravity[i])
            st[M_DISS] += e - avail
            p *= sigma
        st[M_E_OUT] += p * dt
    else:
        st[M_E_IN] -= p * dt
    st[M_SIGMA] = sigma
    st[M_POWER] = p
    st[M_W] = max(e_net_remote, 0.0) - st[M_E_OUT]


@nb.njit(nb.void(F1, U1, nb.boolean, U1, nb.float64, nb.float64, nb.float64, nb.float64, nb.float64, F2, U1,
                 nb.float64, nb.float64, nb.float64, nb.boolean, F1), cache=True, nogil=True, boundscheck=False)
def slave_port(p_raw, p_out, fresh, force, lam, e_in_remote, dt, f_free_n, relax_s, r_ms, ee_s, scale, tau_d,
               window_s, act, st):
    """Slave port, one tick: the reference position ``p_raw`` (master frame, m) as received (``fresh``: a
    newly received one is in ``p_out``, copied into ``p_raw`` here, which saves the caller a numpy copy per
    tick; else ``p_out`` still holds last tick's output), the force ``force[:3]`` the slave measured (master
    frame, N), the power scale ``lam`` (the master's lambda_f: the power the ideal channel reflects); writes
    the reference the mapping takes into ``p_out``.

    Power into the channel ``P = lam F . v_ref`` with ``v_ref`` the offset reference's rate. When ``P < 0``
    (the slave pushing into the environment) would take ``W = e_in_remote - E_out`` below zero, the
    reference's rate gets ``beta F`` (an admittance along the force, Ryu's admittance-type controller) with
    ``beta`` such that the output is exactly ``max(W, 0)``; the offset it leaves is relaxed with time
    constant ``relax_s`` while ``|F| < f_free_n`` (there the port carries no power, so the drift costs none).

    Bounce governor (position path; ``tau_d`` s, 0: off): the slave's measured end-effector ``ee_s`` (slave
    base frame, m, read in place) gives ``v = R_ms^T (ee_s(k) - ee_s(k - 1)) / (s dt)`` (master units, m/s;
    ``r_ms`` the mapping's rotation, ``scale`` its s). While ``|F| >= f_free_n`` the contact normal ``n`` (out of
    the surface) is re-estimated: when the slave slides (the force makes more than 45 deg with the line of ``v``,
    and ``|v| > V_FLOOR_M_S``), ``n`` is ``F`` less its component along ``v`` (Coulomb friction lies along the
    slip), normalised; otherwise it keeps its last value, except that a contact's first tick takes ``F / |F|``
    when no normal is known or the last one is more than 45 deg from it. At a contact's end the rebound speed
    ``v_out = max(v . n, 0)`` is kept. In the flight that follows, for ``window_s``, the reference sent is offset
    by ``-tau_d min(v . n + v_out, 0) n``: a flight under a still reference is passive and lands no faster than it
    left, so an approach faster than ``v_out`` is energy the moving reference put in; through a slave impedance
    of stiffness ``K`` the offset is a normal damping ``K tau_d`` on that excess only. Only with ``act`` and
    ``lam > 0`` (a strategy with a force path); never in contact. The offset is not part of ``v_ref``: it is the
    slave's local damping, below the port.
    ``act`` False: observe only (no offset; ``W`` may go negative)."""
    if fresh:
        for i in range(3):
            p_raw[i] = p_out[i]
    fx, fy, fz = force[0], force[1], force[2]
    if not (math.isfinite(fx) and math.isfinite(fy) and math.isfinite(fz)):
        fx = fy = fz = 0.0
    f2 = fx * fx + fy * fy + fz * fz
    if f2 < f_free_n * f_free_n and relax_s > 0.0:
        k = dt / relax_s
        if k > 1.0:
            k = 1.0
        for i in range(3):
            st[S_OFF + i] -= k * st[S_OFF + i]
    # the bounce governor (position path): the slave's velocity in master units, v_m = R_ms^T (dee / dt) / s
    vx = vy = vz = 0.0
    if st[S_PRIMED] != 0.0:
        ux = (ee_s[0] - st[S_EE]) / (dt * scale)
        uy = (ee_s[1] - st[S_EE + 1]) / (dt * scale)
        uz = (ee_s[2] - st[S_EE + 2]) / (dt * scale)
        vx = r_ms[0, 0] * ux + r_ms[1, 0] * uy + r_ms[2, 0] * uz
        vy = r_ms[0, 1] * ux + r_ms[1, 1] * uy + r_ms[2, 1] * uz
        vz = r_ms[0, 2] * ux + r_ms[1, 2] * uy + r_ms[2, 2] * uz
    for j in range(3):
        st[S_EE + j] = ee_s[j]
    leaving = f2 < f_free_n * f_free_n and st[S_TFLY] == 0.0
    if f2 >= f_free_n * f_free_n:
        # the contact normal: the force less its friction part. Coulomb friction lies along the slip, so while
        # the slave slides (a friction coefficient below 1 keeps the force within 45 deg of the normal, so a
        # velocity more than 45 deg off the force's line is a slide) n is F with its component along v taken
        # out; otherwise (an impact, moving along the normal; or still) the last estimate stays, and a contact's
        # first tick takes F's direction unless the last normal is within 45 deg of it
        inv = 1.0 / math.sqrt(f2)
        ex, ey, ez = fx * inv, fy * inv, fz * inv
        v2 = vx * vx + vy * vy + vz * vz
        fv = 1.0
        if v2 > V_FLOOR_M_S * V_FLOOR_M_S:
            fv = (ex * vx + ey * vy + ez * vz) / math.sqrt(v2)  # cos of the force's angle to the velocity
        if fv * fv < 0.5:
            # sliding, |F x v| > |F . v|: F minus its component along v, normalised
            k = fv / math.sqrt(v2)
            ex, ey, ez = ex - k * vx, ey - k * vy, ez - k * vz
            inv = 1.0 / math.sqrt(ex * ex + ey * ey + ez * ez)
            st[S_N], st[S_N + 1], st[S_N + 2] = ex * inv, ey * inv, ez * inv
        elif st[S_TFLY] != 0.0:  # a contact's first tick, not sliding
            if st[S_TFLY] < 0.0 or ex * st[S_N] + ey * st[S_N + 1] + ez * st[S_N + 2] < SQRT_HALF:
                st[S_N], st[S_N + 1], st[S_N + 2] = ex, ey, ez
        st[S_TFLY] = 0.0
    elif st[S_TFLY] >= 0.0:
        st[S_TFLY] += dt
    vn = vx * st[S_N] + vy * st[S_N + 1] + vz * st[S_N + 2]
    st[S_VN] = vn
    if leaving:
        st[S_VOUT] = vn if vn > 0.0 else 0.0
    # in flight (not in contact, within window_s of its end): the approach speed beyond the rebound, <= 0
    damp = act and lam > 0.0 and st[S_TFLY] > 0.0 and st[S_TFLY] <= window_s and tau_d > 0.0
    ex_v = vn + st[S_VOUT]
    if ex_v > 0.0:
        ex_v = 0.0
    for i in range(3):
        st[S_D + i] = -tau_d * ex_v * st[S_N + i] if damp else 0.0
    if st[S_PRIMED] == 0.0:
        for i in range(3):
            st[S_PREV + i] = p_raw[i] + st[S_OFF + i]
        st[S_PRIMED] = 1.0
    v0 = (p_raw[0] + st[S_OFF] - st[S_PREV]) / dt
    v1 = (p_raw[1] + st[S_OFF + 1] - st[S_PREV + 1]) / dt
    v2 = (p_raw[2] + st[S_OFF + 2] - st[S_PREV + 2]) / dt
    p = lam * (fx * v0 + fy * v1 + fz * v2)
    beta = 0.0
    if p < 0.0:
        avail = e_in_remote + st[S_E_IN] - st[S_E_OUT]
        if avail < 0.0:
            avail = 0.0
        e = -p * dt
        if act and e > avail and f2 > 1e-12 and lam > 0.0:
            # lam F . (v + beta F) dt = -avail
            beta = (-avail / (lam * dt) - (fx * v0 + fy * v1 + fz * v2)) / f2
            st[S_OFF] += beta * fx * dt
            st[S_OFF + 1] += beta * fy * dt
            st[S_OFF + 2] += beta * fz * dt
            st[S_DISS] += e - avail
            e = avail
            p = -avail / dt
        st[S_E_OUT] += e
    else:
        st[S_E_IN] += p * dt
    for i in range(3):
        r = p_raw[i] + st[S_OFF + i]
        st[S_PREV + i] = r
        p_out[i] = r + st[S_D + i]
    st[S_BETA] = beta
    st[S_POWER] = p
    st[S_W] = e_in_remote + st[S_E_IN] - st[S_E_OUT]
