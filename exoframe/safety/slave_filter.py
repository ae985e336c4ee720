"""Slave target shaping: a QP safety filter on the joint velocity, then Ruckig jerk limiting.

Each tick (:meth:`SlaveMotionFilter.apply`):

1. **Request.** The mapping's joint target ``q_req`` (clipped to the joint limits) becomes a velocity request
   ``v_req = ff + k (q_req - q_cmd)``: ``ff`` is the low-passed finite difference of the requests (so a steady
   motion is tracked without lag) and ``k = tracking_gain_per_s`` closes the position loop around the
   shaped command ``q_cmd``. A non-finite request is replaced by "stop" (``v_req = 0``).
2. **QP safety filter.** ``v* = argmin ||v - v_req||^2`` subject to
   * joint speed ``|v_i| <= dq_max_i``;
   * joint position, braking-aware: ``v_i <= sqrt(2 a_b d_i)`` with ``d_i`` the distance to the upper limit
     less the distance covered while the jerk-limited deceleration builds up (``|dq_i| a/j``), ``a_b`` half the
     acceleration limit (and the mirror image for the lower limit) -- the joint slows before its limit;
   * end-effector speed ``||J v|| <= ee_speed_max``: the sphere is approximated by the 26-face polytope
     ``|n_k . J v| <= c`` (13 directions: axes, face and body diagonals) and, since a polytope circumscribes
     the sphere, the solution is then scaled down exactly to ``||J v*|| <= c`` when needed (scaling toward 0
     keeps every other constraint, all of which contain ``v = 0``);
   * optional workspace box as a first-order barrier: ``(J v)_k <= gamma (x_max_k - p_k)`` and
     ``(J v)_k >= gamma (x_min_k - p_k)`` -- the approach speed falls linearly to zero at the face (and from
     outside the box the arm is pulled back in at most half the speed limit).
   The backend is selectable: ``"daqp"`` is called directly (dense active set, warm-started from the previous
   active set: it meets the 50 us budget); any other name goes through ``qpsolvers.solve_qp(solver=name)``
   (one-shot; OSQP this way costs ~1 ms). A failed solve gives ``v* = 0`` (hold).
3. **Ruckig.** The velocity interface drives ``(q_cmd, dq_cmd, ddq_cmd)`` toward ``v*`` with the acceleration
   and jerk limits (phase synchronisation, so the joint velocities move along a straight line and the
   Cartesian speed bound carries over). Ruckig's time-optimal profile keeps ``dq + ddq|ddq|/(2j)`` on the
   target's side, so ``|dq| <= dq_max`` holds along the whole trajectory, and ``|ddq| <= a``, ``|jerk| <= j``
   by construction. A sudden master jump is therefore at most a jerk-limited change of slave velocity.

Arrays are preallocated; per tick the only allocations are inside pinocchio/daqp/ruckig bindings.
"""

from __future__ import annotations

import math

import numpy as np

OK = 0
VEL_LIMITED = 1 << 0  # the QP changed the request (any constraint active)
EE_SPEED_LIMITED = 1 << 1
POS_LIMITED = 1 << 2
WORKSPACE_LIMITED = 1 << 3
NONFINITE_REQUEST = 1 << 4
QP_FAILED = 1 << 5
RUCKIG_ERROR = 1 << 6
STATUS_NAMES = {VEL_LIMITED: "velocity_limited", EE_SPEED_LIMITED: "ee_speed_limited",
                POS_LIMITED: "position_limited", WORKSPACE_LIMITED: "workspace_limited",
                NONFINITE_REQUEST: "nonfinite_request", QP_FAILED: "qp_failed", RUCKIG_ERROR: "ruckig_error"}


def _directions() -> np.ndarray:
    d = []
    for x in (-1, 0, 1):
        for y in (-1, 0, 1):
            for z in (-1, 0, 1):
                if (x, y, z) > (0, 0, 0):
                    d.append(np.array([x, y, z], dtype=float) / math.sqrt(x * x + y * y + z * z))
    return np.array(d)


#: the 13 directions of the Cartesian-speed polytope
SPEED_DIRECTIONS = _directions()


def _vec(x, n: int, what: str) -> np.ndarray:
    a = np.broadcast_to(np.asarray(x, dtype=float), (n,)).copy()
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what} must be finite, got {a.tolist()}")
    return a


class SlaveMotionFilter:
    """Shapes the mapping's joint request into a target the slave robot may follow.

    Args:
        n_dof: number of joints.
        q_min, q_max: joint position limits (n,), rad (already shrunk by any safety margin).
        dq_max, ddq_max, dddq_max: velocity (rad/s), acceleration (rad/s^2), jerk (rad/s^3) limits (n,) or scalar.
        dt_s: tick period, s.
        kinematics: callable ``(q, jac_out (3, n), pos_out (3,))`` (e.g. :class:`EEKinematics`); default:
            built from ``slave`` (pinocchio, from its URDF); None and no slave: no Cartesian constraints.
        slave: the :class:`~exoframe.kinds.slave.SlaveRobot` (only its description is read).
        config: a :class:`~exoframe.safety.config.SlaveSafety` giving the Cartesian limits and backend;
            explicit keyword arguments below override it.
        ee_speed_max_m_s, workspace_min_m, workspace_max_m, barrier_gain_per_s, backend: see config.
        tracking_gain_per_s: position-loop gain k, 1/s.
        ff_filter_hz: cut-off of the request-rate low-pass, Hz.
        ee_speed_margin: the QP bounds the Cartesian speed at this fraction of the limit (the rest absorbs
            Ruckig's transient toward the QP velocity and the Jacobian's change within a tick).

    Attributes after each :meth:`apply`: ``q_cmd``, ``dq_cmd``, ``ddq_cmd`` (shaped state), ``v_qp`` (QP
    solution), ``ee_pos_m`` / ``ee_speed_m_s`` (at the new command), ``status``.
    """

    def __init__(self, n_dof, q_min, q_max, dq_max, ddq_max, dddq_max, dt_s, *, kinematics=None, slave=None,
                 config=None, ee_speed_max_m_s=None, workspace_min_m=None, workspace_max_m=None,
                 barrier_gain_per_s=None, backend=None, tracking_gain_per_s: float = 10.0,
                 ff_filter_hz: float = 10.0, ee_speed_margin: float = 0.95,
                 momentum_gain: float = 3.0) -> None:
        import ruckig

        from exoframe.safety.config import SlaveSafety

        n = self.n = int(n_dof)
        if n < 1:
            raise ValueError(f"n_dof must be >= 1, got {n_dof}")
        if not (dt_s > 0 and math.isfinite(dt_s)):
            raise ValueError(f"dt_s must be a finite period > 0 s, got {dt_s!r}")
        self.dt_s = float(dt_s)
        self.q_min = _vec(q_min, n, "q_min")
        self.q_max = _vec(q_max, n, "q_max")
        if not np.all(self.q_min < self.q_max):
            raise ValueError(f"joint limits need q_min < q_max; got {self.q_min.tolist()} / {self.q_max.tolist()}")
        self.dq_max = _vec(dq_max, n, "dq_max")
        self.ddq_max = _vec(ddq_max, n, "ddq_max")
        self.dddq_max = _vec(dddq_max, n, "dddq_max")
        for name, a in (("dq_max", self.dq_max), ("ddq_max", self.ddq_max), ("dddq_max", self.dddq_max)):
            if not np.all(a > 0):
                raise ValueError(f"{name} must be > 0 on every joint, got {a.tolist()}")
        cfg = config if config is not None else SlaveSafety()
        self.ee_speed_max_m_s = float(ee_speed_max_m_s if ee_speed_max_m_s is not None else cfg.ee_speed_max_m_s)
        lo = workspace_min_m if workspace_min_m is not None else cfg.workspace_min_m
        hi = workspace_max_m if workspace_max_m is not None else cfg.workspace_max_m
        self.workspace_min_m = None if lo is None else np.asarray(lo, dtype=float)
        self.workspace_max_m = None if hi is None else np.asarray(hi, dtype=float)
        if (self.workspace_min_m is None) != (self.workspace_max_m is None):
            raise ValueError("give both workspace_min_m and workspace_max_m, or neither")
        self.barrier_gain = float(barrier_gain_per_s if barrier_gain_per_s is not None else cfg.barrier_gain_per_s)
        self.backend = backend if backend is not None else cfg.qp_backend
        import qpsolvers

        if self.backend not in qpsolvers.available_solvers:
            raise ValueError(f"QP backend {self.backend!r} is not installed; installed: "
                             f"{', '.join(qpsolvers.available_solvers)}")
        self.k = float(tracking_gain_per_s)
        rc = 1.0 / (2.0 * math.pi * ff_filter_hz)
        self._ff_alpha = self.dt_s / (rc + self.dt_s)
        if kinematics is None and slave is not None:
            from exoframe.safety.slave_kinematics import EEKinematics

            kinematics = EEKinematics.from_slave(slave)
        self.kin = kinematics
        self.cartesian = kinematics is not None
        self.has_box = self.cartesian and self.workspace_min_m is not None
        # braking: deceleration budget for the position bound, and the jerk ramp-up time a/j
        self._a_brake = 0.5 * self.ddq_max
        self._t_ramp = self.ddq_max / self.dddq_max

        # state
        self.q_cmd = np.zeros(n)
        self.dq_cmd = np.zeros(n)
        self.ddq_cmd = np.zeros(n)
        self.v_qp = np.zeros(n)
        self.ee_pos_m = np.zeros(3)
        self.status = OK
        self._have_prev = False
        # QP data: rows = 13 speed directions (+ 3 box axes)
        m = len(SPEED_DIRECTIONS) + (3 if self.has_box else 0)
        self._m = m
        self._H = np.eye(n)
        self._f = np.zeros(n)
        self._A = np.zeros((m, n))
        self._bu = np.zeros(n + m)
        self._bl = np.zeros(n + m)
        self._sense = np.zeros(n + m, dtype=np.int32)
        self._J = np.zeros((3, n))
        self._p = np.zeros(3)
        self._v = np.zeros(n)
        self._t1 = np.zeros(n)
        self._t2 = np.zeros(n)
        self._jv = np.zeros(3)
        self._zeros = np.zeros(n)
        # Python-float copies for the scalar loop in apply()
        self._qmin, self._qmax, self._vmax = self.q_min.tolist(), self.q_max.tolist(), self.dq_max.tolist()
        self._ab2 = (2.0 * self._a_brake).tolist()
        self._tramp = self._t_ramp.tolist()
        self._qreq_prev = [0.0] * n
        self._ffl = [0.0] * n
        self._ubl, self._lbl, self._fl = [0.0] * n, [0.0] * n, [0.0] * n
        self._wmin = None if self.workspace_min_m is None else self.workspace_min_m.tolist()
        self._wmax = None if self.workspace_max_m is None else self.workspace_max_m.tolist()
        #: the QP's speed bound: a margin under the limit absorbs Ruckig's transient and the Jacobian's
        #: change over one tick
        self._c_qp = ee_speed_margin * self.ee_speed_max_m_s
        self._c_now = self._c_qp
        self.momentum_gain = float(momentum_gain)
        self._inv_2j = 0.5 / self.dddq_max
        self._inv_j = 1.0 / self.dddq_max
        self._Jp = np.zeros((3, n))
        self._G1, self._G2, self._G3 = np.zeros((13, n)), np.zeros((13, n)), np.zeros((13, n))
        self._fz_lo, self._fz_hi = np.zeros(n), np.zeros(n)
        self._bits = np.array([[(c >> i) & 1 for i in range(n)] for c in range(1 << n)], dtype=float)
        self._corners = np.zeros((1 << n, n))
        self._cv = np.zeros((1 << n, 3))
        self._colnorm = np.zeros(n)
        self._bw = np.zeros(n)
        self._Jw = np.zeros((3, n))
        self._jl = np.zeros(3)
        self._lol, self._hil = [0.0] * n, [0.0] * n
        self._inv2jl = (0.5 / self.dddq_max).tolist()
        self._jdt2l = (self.dddq_max * self.dt_s ** 2).tolist()
        self._inv_jmin = float(1.0 / self.dddq_max.min())
        self._jdt2 = self.dddq_max * self.dt_s ** 2
        self._freeze = False
        self.s_box_m_s = 0.0
        #: freeze threshold (a hair under the limit: the Jacobian extrapolation is first order)
        self._c_lim = 0.98 * self.ee_speed_max_m_s
        self._J_prev = np.zeros((3, n))
        self._J_prev_ok = False
        self._bu_n, self._bl_n = self._bu[:n], self._bl[:n]
        self._bu_rows, self._bl_rows = self._bu[n:n + 13], self._bl[n:n + 13]
        self._bu[n:n + 13] = self._c_qp
        self._bl[n:n + 13] = -self._c_qp
        # Ruckig, velocity interface, phase-synchronised
        self._otg = ruckig.Ruckig(n, self.dt_s)
        self._inp = inp = ruckig.InputParameter(n)
        self._out = ruckig.OutputParameter(n)
        inp.control_interface = ruckig.ControlInterface.Velocity
        inp.synchronization = ruckig.Synchronization.Phase
        inp.max_velocity = self.dq_max.tolist()
        self._amax_list = self.ddq_max.tolist()
        self._jmax_list = self.dddq_max.tolist()
        inp.max_acceleration = self._amax_list
        inp.max_jerk = self._jmax_list
        self._limits_scaled = False
        inp.target_acceleration = [0.0] * n
        self._ruckig_error = ruckig.Result.Error
        self.reset(np.clip(np.zeros(n), self.q_min, self.q_max))

    # ------------------------------------------------------------------------------------------------
    def reset(self, q_now) -> None:
        """Start from rest at ``q_now`` (the robot's measured joints), rad."""
        q = np.asarray(q_now, dtype=float)
        if q.shape != (self.n,) or not np.all(np.isfinite(q)):
            raise ValueError(f"reset needs {self.n} finite joint values, got {q!r}")
        self.q_cmd[:] = q
        self.dq_cmd[:] = 0.0
        self.ddq_cmd[:] = 0.0
        self.v_qp[:] = 0.0
        for i in range(self.n):
            self._ffl[i] = 0.0
        self._have_prev = False
        self._sense[:] = 0
        inp = self._inp
        inp.current_position = q.tolist()
        inp.current_velocity = [0.0] * self.n
        inp.current_acceleration = [0.0] * self.n
        if getattr(self, "_limits_scaled", False):
            self._restore_limits()
        if self.cartesian:
            self.kin(self.q_cmd, self._J, self.ee_pos_m)
        self._J_prev_ok = False

    # ------------------------------------------------------------------------------------------------
    def apply(self, q_request: np.ndarray, q_out: np.ndarray, dq_out: np.ndarray) -> int:
        """Fill ``q_out`` / ``dq_out`` (n,) with the next shaped target toward ``q_request``; return a status."""
        n = self.n
        status = OK
        f = self._f
        q = self.q_cmd
        # 1. request, 2a. per-joint bounds and the unwinding box: a scalar loop over <= 12 joints is several
        # times cheaper than a chain of small numpy calls
        qc = q.tolist()
        dqc = self.dq_cmd.tolist()
        ac = self.ddq_cmd.tolist()
        if math.isfinite(float(np.dot(q_request, self._zeros))):
            qr = q_request.tolist()
            fresh = self._have_prev
            self._have_prev = True
        else:
            qr = None  # v_req = 0: brake
            self._have_prev = False
            status |= NONFINITE_REQUEST
        qmin, qmax, vmax, ab, tr = self._qmin, self._qmax, self._vmax, self._ab2, self._tramp
        prev, ff = self._qreq_prev, self._ffl
        alpha, inv_dt, k = self._ff_alpha, 1.0 / self.dt_s, self.k
        inv2j, jdt2, two_dt = self._inv2jl, self._jdt2l, 2.0 * self.dt_s
        sqrt = math.sqrt
        ubl, lbl, fl, lol, hil = self._ubl, self._lbl, self._fl, self._lol, self._hil
        w2 = g2 = amax_abs = 0.0
        for i in range(n):
            x = qc[i]
            v0 = dqc[i]
            if qr is None:
                fl[i] = 0.0
                ff[i] = 0.0
            else:
                r = qr[i]
                r = qmin[i] if r < qmin[i] else (qmax[i] if r > qmax[i] else r)
                if fresh:
                    ff[i] += alpha * ((r - prev[i]) * inv_dt - ff[i])
                prev[i] = r
                fl[i] = -(ff[i] + k * (r - x))
            # braking-aware position bounds: v <= sqrt(2 a_b (d - |dq| a/j))
            ramp = abs(v0) * tr[i]
            d = qmax[i] - x - ramp
            hi = sqrt(ab[i] * d) if d > 0.0 else 0.0
            d = x - qmin[i] - ramp
            lo = -sqrt(ab[i] * d) if d > 0.0 else 0.0
            ubl[i] = hi if hi < vmax[i] else vmax[i]
            lbl[i] = lo if lo > -vmax[i] else -vmax[i]
            # unwinding box [dq, v_pred], v_pred = dq + ddq|ddq|/(2j); one-tick growth 2|ddq| dt + j dt^2
            a = ac[i]
            aa = a if a >= 0.0 else -a
            vp = v0 + a * aa * inv2j[i]
            if vp < v0:
                lol[i], hil[i] = vp, v0
            else:
                lol[i], hil[i] = v0, vp
            w2 += (vp - v0) * (vp - v0)
            g = two_dt * aa + jdt2[i]
            g2 += g * g
            if aa > amax_abs:
                amax_abs = aa
        f[:] = fl
        self._bu_n[:] = ubl
        self._bl_n[:] = lbl
        v = self._v
        lam = None
        self._freeze = False
        if self.cartesian:
            lam = self._cartesian(q, f, lol, hil, w2, g2, amax_abs)
            ok = lam is not None
        else:
            np.negative(f, out=v)
            np.minimum(v, self._bu_n, out=v)
            np.maximum(v, self._bl_n, out=v)
            ok = True
        if not ok:
            v[:] = 0.0
            status |= QP_FAILED
        else:
            # numerical tolerance of the solver: never hand Ruckig a target outside the bounds
            np.minimum(v, self._bu_n, out=v)
            np.maximum(v, self._bl_n, out=v)
            if self.cartesian:
                np.dot(self._Jp, v, out=self._jv)
                sp = math.sqrt(float(np.dot(self._jv, self._jv)))
                c = self._c_now
                if sp > c:
                    v *= c / sp
                    status |= EE_SPEED_LIMITED
                if self._freeze:
                    self._slow_down(v)
                    status |= EE_SPEED_LIMITED
            if self._limits_scaled and not self._freeze:
                self._restore_limits()
            if lam is not None and lam.any():
                status |= VEL_LIMITED
                if lam[n:n + 13].any():
                    status |= EE_SPEED_LIMITED
                if self.has_box and lam[n + 13:].any():
                    status |= WORKSPACE_LIMITED
            elif lam is None and float(np.dot(v + f, v + f)) > 1e-12:
                status |= VEL_LIMITED
        self.v_qp[:] = v
        # 3. Ruckig: jerk-limited step toward v*
        inp, out = self._inp, self._out
        inp.target_velocity = v.tolist()
        res = self._otg.update(inp, out)
        if res.value < 0:  # Error* results: keep the previous command (never a jump)
            status |= RUCKIG_ERROR
        else:
            out.pass_to_input(inp)
            q[:] = out.new_position
            self.dq_cmd[:] = out.new_velocity
            self.ddq_cmd[:] = out.new_acceleration
        q_out[:] = q
        dq_out[:] = self.dq_cmd
        self.status = status
        return status

    @property
    def ee_speed_m_s(self) -> float:
        """End-effector speed of the current command, m/s (Jacobian of this tick's start; not on the hot path)."""
        if not self.cartesian:
            return math.nan
        jv = self._J @ self.dq_cmd
        return float(math.sqrt(jv @ jv))

    def _cartesian(self, q, f, lol, hil, w2, g2, amax_abs):
        """Kinematics, the Cartesian rows and the speed guard, then the QP; returns the duals or None."""
        n = self.n
        J, p, Jp, A = self._J, self.ee_pos_m, self._Jp, self._A
        self.kin(q, J, p)
        # The Jacobian is extrapolated over the unwinding time T = max|ddq|/j + dt from its change over the
        # last tick (the same joint speed moves the hand faster as the arm stretches); the speed rows use it
        # because Ruckig lands on the target about T from now.
        if self._J_prev_ok:
            np.subtract(J, self._J_prev, out=Jp)
            Jp *= (amax_abs * self._inv_jmin + self.dt_s) / self.dt_s
            Jp += J
        else:
            Jp[:] = J
        self._J_prev[:] = J
        self._J_prev_ok = True
        np.dot(SPEED_DIRECTIONS, Jp, out=A[:13])
        # Speed guard. Each joint's velocity moves monotonically from dq to v_pred while it unwinds, but the
        # joints do not keep step: the hand's speed is bounded by the fastest corner of the box [dq, v_pred]
        # (||J v|| is convex). A cheap upper bound ||J dq|| + ||J||_F ||v_pred - dq|| is tried first; the 2^n
        # corners are evaluated only when that bound is near the limit. One more tick grows the box by at
        # most g_i = 2|ddq_i| dt + j dt^2 per joint (a hand-speed growth <= ||J||_F ||g||). If the grown box
        # could pass the limit: freeze (see _slow_down).
        jv = self._jv
        jf = Jp.ravel()
        fro = math.sqrt(float(np.dot(jf, jf)))
        growth = fro * math.sqrt(g2)
        if w2 == 0.0:  # all accelerations zero: the box is the point dq
            np.dot(Jp, self.dq_cmd, out=jv)
            s_box = math.sqrt(float(np.dot(jv, jv)))
        else:
            lo_b, hi_b = self._fz_lo, self._fz_hi
            lo_b[:] = lol
            hi_b[:] = hil
            # cheap bound: ||J centre|| + sum_i ||J_i|| half-width_i; the corners only when it is near the limit
            np.add(lo_b, hi_b, out=self._bw)
            self._bw *= 0.5
            np.dot(Jp, self._bw, out=jv)
            np.multiply(Jp, Jp, out=self._Jw)
            np.sqrt(self._Jw.sum(axis=0), out=self._colnorm)
            np.subtract(hi_b, lo_b, out=self._bw)
            s_box = math.sqrt(float(np.dot(jv, jv))) + 0.5 * float(np.dot(self._colnorm, self._bw))
            if s_box + growth >= self._c_lim:
                s_box = self._box_speed(lo_b, hi_b)
        self.s_box_m_s = s_box
        self._freeze = s_box + growth >= self._c_lim
        # momentum correction: a predicted speed over the QP bound pulls the bound in by the excess
        c = self._c_qp
        if s_box > c:
            c = c - self.momentum_gain * (s_box - c)
            c = c if c > 0.0 else 0.0
        self._c_now = c
        self._bu_rows[:] = c
        self._bl_rows[:] = -c
        # scale the request uniformly to the Cartesian bound first: it keeps the direction of the operator's
        # motion, and stops the QP from buying a slow hand with large opposing null-space joint velocities,
        # whose cancellation breaks while Ruckig moves each joint at its own pace
        np.dot(Jp, f, out=jv)
        s_req = math.sqrt(float(np.dot(jv, jv)))
        if s_req > c:
            f *= c / s_req
        if self.has_box:
            A[13:16] = J
            g = self.barrier_gain
            half = 0.5 * self.ee_speed_max_m_s
            pl = p.tolist()
            bu, bl = self._bu, self._bl
            for j in range(3):
                up = g * (self._wmax[j] - pl[j])
                lo = g * (self._wmin[j] - pl[j])
                # from outside the box: pulled back in at no more than half the speed limit
                bu[n + 13 + j] = up if up > -half else -half
                bl[n + 13 + j] = lo if lo < half else half
        return self._solve(self._v)

    def _slow_down(self, v: np.ndarray) -> None:
        """Freeze: replace the target by beta*dq (slower along the current velocity).

        With ddq parallel to dq (or ~zero) every joint's change is proportional, Ruckig's phase synchronisation
        keeps the path on the straight line to beta*dq and the hand's speed falls monotonically. Otherwise the
        box widened to include beta*dq is used only if none of its corners is faster; if one is, the target
        is clipped into the unwinding box, so every joint unwinds at once and the next box nests in this one.
        """
        dq = self.dq_cmd
        np.dot(self._Jp, dq, out=self._jv)
        s_now = math.sqrt(float(np.dot(self._jv, self._jv)))
        beta = self._c_qp / s_now if s_now > self._c_qp else 1.0
        np.multiply(dq, beta, out=v)
        a = self.ddq_cmd
        aa = float(np.dot(a, a))
        dd = float(np.dot(dq, dq))
        mu = float(np.dot(a, dq)) / dd if dd > 0.0 else 0.0
        np.multiply(dq, mu, out=self._t1)
        self._t1 -= a
        # (an acceleration under 1e-3 rad/s^2 bends the path by < a^2/2j ~ 1e-8 rad/s: negligible)
        straight = aa < 1e-6 or (mu <= 0.0 and float(np.dot(self._t1, self._t1)) <= 1e-6 * aa)
        if straight:
            # Ruckig does not always manage phase synchronisation (small changes fall back to time sync,
            # whose per-joint profiles differ in shape); scaling each joint's acceleration and jerk limits by
            # its share of the change makes every profile the same curve, so the path is exactly the line
            self._scale_limits(dq)
            return
        if self._limits_scaled:
            self._restore_limits()
        np.minimum(self._fz_lo, v, out=self._t1)
        np.maximum(self._fz_hi, v, out=self._t2)
        if self._box_speed(self._t1, self._t2) > self.s_box_m_s + 1e-9:
            np.minimum(v, self._fz_hi, out=v)
            np.maximum(v, self._fz_lo, out=v)

    def _scale_limits(self, direction: np.ndarray) -> None:
        r = np.abs(direction)
        m = float(r.max())
        if m <= 0.0:
            return
        r /= m
        np.maximum(r, 1e-6, out=r)  # Ruckig needs positive limits; such a joint barely moves anyway
        inp = self._inp
        inp.max_acceleration = (self.ddq_max * r).tolist()
        inp.max_jerk = (self.dddq_max * r).tolist()
        self._limits_scaled = True

    def _restore_limits(self) -> None:
        inp = self._inp
        inp.max_acceleration = self._amax_list
        inp.max_jerk = self._jmax_list
        self._limits_scaled = False

    def _box_speed(self, lo: np.ndarray, hi: np.ndarray) -> float:
        """max ||J_pred v|| over the joint-velocity box [lo, hi] (at its 2^n corners), m/s."""
        # corner c = lo + bits_c * (hi - lo), so J c = J lo + bits_c (J diag(hi - lo))
        np.subtract(hi, lo, out=self._bw)
        np.multiply(self._Jp, self._bw, out=self._Jw)
        np.dot(self._bits, self._Jw.T, out=self._cv)
        np.dot(self._Jp, lo, out=self._jl)
        self._cv += self._jl
        np.multiply(self._cv, self._cv, out=self._cv)
        return math.sqrt(float(self._cv.sum(axis=1).max()))

    # ------------------------------------------------------------------------------------------------
    def _solve(self, v_out: np.ndarray):
        """Solve the QP into ``v_out``; return the dual vector (bounds then rows), or None on failure."""
        n = self.n
        if self.backend == "daqp":
            import daqp

            x, _fval, flag, info = daqp.solve(self._H, self._f, self._A, self._bu, self._bl, self._sense)
            if flag < 1:
                return None
            v_out[:] = x
            if not math.isfinite(float(np.dot(v_out, self._zeros))):
                return None
            return info["lam"]
        import qpsolvers

        m = self._m
        G = np.vstack([self._A, -self._A])
        h = np.concatenate([self._bu[n:n + m], -self._bl[n:n + m]])
        x = qpsolvers.solve_qp(self._H, self._f, G, h, lb=self._bl[:n].copy(), ub=self._bu[:n].copy(),
                               solver=self.backend)
        if x is None or not np.all(np.isfinite(x)):
            return None
        v_out[:] = x
        # active constraints (for the status bits only), in daqp's layout
        tol = 1e-6
        Av = self._A @ x
        act_b = (x >= self._bu[:n] - tol) | (x <= self._bl[:n] + tol)
        act_r = (Av >= self._bu[n:n + m] - tol) | (Av <= self._bl[n:n + m] + tol)
        return np.concatenate([act_b, act_r]).astype(float)
