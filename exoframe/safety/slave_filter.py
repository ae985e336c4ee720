"""Slave target shaping: a QP safety filter on the joint velocity, then Ruckig jerk limiting.

Each tick (:meth:`SlaveMotionFilter.apply`):

1. **Request.** The mapping's joint target ``r`` (clipped to the joint limits) becomes a velocity request
   ``v_req = ff + corr(r_prev - q_cmd)``: ``ff = (r - r_prev)/dt`` is the request's own rate (so a steady
   motion passes through with no lag) and ``corr`` closes the loop on what the command still lags,
   ``sign(e) min(|e|/dt, sqrt(2 a_b |e|))`` -- deadbeat for small lags, and for large ones (a master jump)
   never faster than the joint can brake from before it arrives. A non-finite request means "stop".
2. **QP safety filter.** ``v* = argmin ||v - v_req||^2`` subject to
   * joint speed ``|v_i| <= dq_max_i``; joint position, braking-aware: ``v_i <= sqrt(2 a_b d_i)`` with ``d_i``
     the distance to the limit less what the jerk-limited deceleration takes to build up (``|dq_i| a/j``);
   * end-effector speed ``||J v|| <= c``: the request is first scaled uniformly onto the sphere (keeping the
     operator's direction and avoiding null-space cancellations); the QP sees the 26-face polytope
     ``|n_k . J v| <= c`` (13 directions), and its solution is scaled exactly onto the sphere;
     ``c`` = margin x limit less the largest speed Ruckig's acceleration unwinding can add
     (``||J||_F ||ddq^2 / 2j||``), so the shaped command stays under the limit too;
   * optional workspace box as a first-order barrier ``(J v)_k <= gamma (x_max_k - p_k)``,
     ``(J v)_k >= gamma (x_min_k - p_k)``: the hand slows linearly to zero at the face.
   When no constraint binds (the usual tick) the clipped request *is* the solution and no QP is solved.
   Steps 1 and 2's checks run as one compiled pass (:mod:`exoframe._kernels.slave_filter`).
   The backend is selectable: ``"daqp"`` is called directly (dense active set, ~10 us); any other installed
   name goes through ``qpsolvers.solve_qp`` (one-shot; OSQP this way costs ~1 ms). A failed solve: ``v* = 0``.
3. **Ruckig.** The velocity interface moves ``(q_cmd, dq_cmd, ddq_cmd)`` toward ``v*`` within the
   acceleration and jerk limits (phase-synchronised: the joint velocities move along a straight line, so
   the Cartesian bound holds along the way). A sudden master jump becomes a jerk-limited move.

The slave's joint acceleration and jerk limits are the robot's own (a Panda: 7.5-20 rad/s^2,
3750-10000 rad/s^3), lowered by the profile if it asks; the paper's 3.6 rad/s^2 and 120 deg/s are limits
of the operator's joints and are enforced on the master (:mod:`exoframe.safety.master_envelope`).
"""

from __future__ import annotations

import math

import numpy as np

from exoframe._kernels.common import entry
from exoframe._kernels.slave_filter import (
    BARRIER_GAIN,
    BARRIER_HI,
    BARRIER_LO,
    BOX_MAX,
    BOX_MIN,
    BOX_ROWS,
    C_CAP,
    C_NOMINAL,
    CARTESIAN,
    EE_SPEED_LIMITED,
    HAS_BOX,
    HAVE_PREV,
    INV_DT,
    LB,
    NEED_QP,
    NONFINITE_REQUEST,
    OK,
    POS_LIMITED,
    RETURN_SPEED,
    SC_SIZE,
    UB,
    VEL_LIMITED,
    W_ROWS,
    WORKSPACE_LIMITED,
    V,
    plan_velocity,
)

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
        ee_speed_margin: the filter aims at this fraction of the Cartesian limit.

    Attributes after each :meth:`apply`: ``q_cmd``, ``dq_cmd``, ``ddq_cmd`` (shaped state), ``v_qp`` (filter
    solution), ``ee_pos_m`` (at the start of the tick), ``status``, ``qp_solves`` (ticks that needed the QP).
    """

    def __init__(self, n_dof, q_min, q_max, dq_max, ddq_max, dddq_max, dt_s, *, kinematics=None, slave=None,
                 config=None, ee_speed_max_m_s=None, workspace_min_m=None, workspace_max_m=None,
                 barrier_gain_per_s=None, backend=None, ee_speed_margin: float = 0.95, **_ignored) -> None:
        import ruckig

        from exoframe.safety.config import SlaveSafety

        n = self.n = int(n_dof)
        if n < 1:
            raise ValueError(f"n_dof must be >= 1, got {n_dof}")
        if not (dt_s > 0 and math.isfinite(dt_s)):
            raise ValueError(f"dt_s must be a finite period > 0 s, got {dt_s!r}")
        self.dt_s = dt = float(dt_s)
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
        from exoframe.safety.config import check_qp_backend

        check_qp_backend(self.backend)
        if kinematics is None and slave is not None:
            from exoframe.safety.slave_kinematics import EEKinematics

            kinematics = EEKinematics.from_slave(slave)
        self.kin = kinematics
        self.cartesian = kinematics is not None
        self.has_box = self.cartesian and self.workspace_min_m is not None
        self.margin = float(ee_speed_margin)

        # state: q_cmd, dq_cmd, ddq_cmd are rows of one (3, n) block the compiled pass reads at once
        self._x = np.zeros((3, n))
        self._x_flat = self._x.reshape(-1)  # (Ruckig's three output lists are written in one assignment)
        self.q_cmd, self.dq_cmd, self.ddq_cmd = self._x[0], self._x[1], self._x[2]
        self.ee_pos_m = np.zeros(3)
        self.status = OK
        self.qp_solves = 0
        self._have_prev = False
        # per-joint constants and per-tick work rows, laid out for :func:`plan_velocity`
        # jerk-limited stop from v (no acceleration plateau) covers v sqrt(v / j): v_stop(e) = (j e^2)^(1/3);
        # 0.3 (v_stop x 0.67) keeps a reserve for the acceleration already under way
        self._par = np.vstack([self.q_min, self.q_max, self.dq_max,
                               2.0 * 0.5 * self.ddq_max,  # 2 a_b, a_b = a_max / 2 (the rest absorbs jerk)
                               self.ddq_max / self.dddq_max, 0.3 * self.dddq_max, 0.5 / self.dddq_max])
        self._w = np.zeros((W_ROWS, n))
        self._v, self._ub, self._lb = self._w[V], self._w[UB], self._w[LB]
        self.v_qp = self._v  # the solution is the work row the plan and the QP leave it in (no copy)
        self._box = np.zeros((BOX_ROWS, 3))
        self._box_hi, self._box_lo = self._box[BARRIER_HI], self._box[BARRIER_LO]
        if self.has_box:
            self._box[BOX_MIN], self._box[BOX_MAX] = self.workspace_min_m, self.workspace_max_m
        # the pass's scalars (C_CAP is written by it); flags: which constraints exist (HAVE_PREV added per tick)
        self._sc = np.zeros(SC_SIZE)
        self._sc[INV_DT] = 1.0 / dt
        self._sc[C_NOMINAL] = self.margin * self.ee_speed_max_m_s
        self._sc[BARRIER_GAIN] = self.barrier_gain
        self._sc[RETURN_SPEED] = 0.5 * self.ee_speed_max_m_s
        self._flags = (CARTESIAN if self.cartesian else 0) | (HAS_BOX if self.has_box else 0)
        self._J = np.zeros((3, n))
        self._jv = np.zeros(3)
        self._zeros = np.zeros(n)
        self._plan = entry(plan_velocity)  # apply() converts the one outside array (q_request) first
        # QP data (daqp layout: bounds first, then rows: 13 speed directions (+ 3 box axes))
        m = len(SPEED_DIRECTIONS) + (3 if self.has_box else 0)
        self._m = m
        self._H = np.eye(n)
        self._f = np.zeros(n)
        self._A = np.zeros((m, n))
        self._bu = np.zeros(n + m)
        self._bl = np.zeros(n + m)
        self._sense = np.zeros(n + m, dtype=np.int32)
        # Ruckig, velocity interface, phase-synchronised
        self._otg = ruckig.Ruckig(n, dt)
        self._inp = inp = ruckig.InputParameter(n)
        self._out = ruckig.OutputParameter(n)
        inp.control_interface = ruckig.ControlInterface.Velocity
        inp.synchronization = ruckig.Synchronization.Phase
        inp.max_velocity = self.dq_max.tolist()
        inp.max_acceleration = self.ddq_max.tolist()
        inp.max_jerk = self.dddq_max.tolist()
        inp.target_acceleration = [0.0] * n
        # the Jacobian of this tick's command, on the filter's own arrays
        if self.cartesian and hasattr(kinematics, "bind"):
            self._kin_now = kinematics.bind(self.q_cmd, self._J, self.ee_pos_m)
        elif self.cartesian:
            self._kin_now = lambda: kinematics(self.q_cmd, self._J, self.ee_pos_m)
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
        self._have_prev = False
        self._sense[:] = 0
        inp = self._inp
        inp.current_position = q.tolist()
        inp.current_velocity = [0.0] * self.n
        inp.current_acceleration = [0.0] * self.n
        if self.cartesian:
            self._kin_now()

    @property
    def ee_speed_m_s(self) -> float:
        """End-effector speed of the current command, m/s (Jacobian of this tick's start)."""
        if not self.cartesian:
            return math.nan
        jv = self._J @ self.dq_cmd
        return float(math.sqrt(jv @ jv))

    # ------------------------------------------------------------------------------------------------
    def apply(self, q_request: np.ndarray, q_out: np.ndarray, dq_out: np.ndarray) -> int:
        """Fill ``q_out`` / ``dq_out`` (n,) with the next shaped target toward ``q_request``; return a status."""
        q_request = np.asarray(q_request, dtype=np.float64)
        if q_request.shape != (self.n,):
            raise ValueError(f"q_request must have shape ({self.n},), got {q_request.shape}")
        J, p = self._J, self.ee_pos_m
        if self.cartesian:
            self._kin_now()
        status = self._plan(q_request, self._x, self._par, self._w, J, p, self._box, self._sc,
                            self._flags | HAVE_PREV if self._have_prev else self._flags)
        self._have_prev = not status & NONFINITE_REQUEST
        v = self._v
        if status & NEED_QP:
            status = (status ^ NEED_QP) | self._qp(v, self._sc[C_CAP])
        # Ruckig: jerk-limited step toward v*
        inp, out = self._inp, self._out
        inp.target_velocity = v.tolist()
        if int(self._otg.update(inp, out)) < 0:  # Error* results: keep the previous command (never a jump)
            status |= RUCKIG_ERROR
        else:
            out.pass_to_input(inp)
            self._x_flat[:] = out.new_position + out.new_velocity + out.new_acceleration
        q_out[:] = self.q_cmd
        dq_out[:] = self.dq_cmd
        self.status = status
        return status

    def _qp(self, v: np.ndarray, c: float) -> int:
        """The QP: min ||v - v_req||^2 over the joint bounds, the speed polytope (cap ``c``) and the box rows.

        ``v`` holds the request on entry and the solution on return; returns extra status bits."""
        n = self.n
        J, jv, ub, lb = self._J, self._jv, self._ub, self._lb
        self.qp_solves += 1
        A, bu, bl = self._A, self._bu, self._bl
        np.dot(SPEED_DIRECTIONS, J, out=A[:13])
        bu[:n] = ub
        bl[:n] = lb
        bu[n:n + 13] = c
        bl[n:n + 13] = -c
        if self.has_box:
            A[13:16] = J
            bu[n + 13:] = self._box_hi
            bl[n + 13:] = self._box_lo
        np.negative(v, out=self._f)
        if not self._solve(v):
            v.fill(0.0)
            return QP_FAILED
        np.minimum(v, ub, out=v)  # solver tolerance: never hand Ruckig a target outside the bounds
        np.maximum(v, lb, out=v)
        np.dot(J, v, out=jv)
        s = math.sqrt(float(np.dot(jv, jv)))
        if s > c:  # the polytope circumscribes the sphere: scale onto it (0 satisfies every other bound)
            v *= c / s
        return 0

    def _solve(self, v_out: np.ndarray) -> bool:
        """Solve the QP into ``v_out``; False on failure."""
        n = self.n
        if self.backend == "daqp":
            import daqp

            x, _fval, flag, _info = daqp.solve(self._H, self._f, self._A, self._bu, self._bl, self._sense)
            if flag < 1:
                return False
            v_out[:] = x
            return math.isfinite(float(np.dot(v_out, self._zeros)))
        import qpsolvers

        m = self._m
        G = np.vstack([self._A, -self._A])
        h = np.concatenate([self._bu[n:n + m], -self._bl[n:n + m]])
        x = qpsolvers.solve_qp(self._H, self._f, G, h, lb=self._bl[:n].copy(), ub=self._bu[:n].copy(),
                               solver=self.backend)
        if x is None or not np.all(np.isfinite(x)):
            return False
        v_out[:] = x
        return True
