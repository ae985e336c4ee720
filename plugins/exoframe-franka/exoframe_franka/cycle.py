"""The per-1 kHz-cycle logic of the Franka slave, free of I/O: (latest target, robot state) -> command.

Teleop targets arrive at the session rate (500 Hz); libfranka's callback runs at 1 kHz. Each cycle the
latest target (q*, dq*, and ddq* from the difference of successive target rates) is extrapolated to the end
of the cycle (so a 500 Hz stream becomes a continuous 1 kHz reference) and handed to Ruckig as its new target
state, each joint on its own (no synchronisation: joints track their own targets). Ruckig's next state
(q_d, dq_d) is jerk-, acceleration- and velocity-limited, so the robot never sees a discontinuity that would
trigger libfranka's reflexes.
Cartesian impedance mode (the default) commands the shared law of :mod:`exoframe.slave_control` around the
end-effector pose of (q_d) with posture q_d (:class:`~exoframe_franka.cartesian_torque.CartesianTorque`);
joint impedance mode commands

    tau = K (q_d - q) + D (dq_d - dq) + coriolis(q, dq)        (libfranka adds gravity itself)

clipped to the Panda's torque limits; joint position mode commands q_d directly.
"""

from __future__ import annotations

import numpy as np

from exoframe_franka import panda_limits as L


class CycleState:
    """One libfranka state sample the cycle needs: q, dq (7,), coriolis (7,) N m, O_F_ext_hat_K (6,)."""

    __slots__ = ("q", "dq", "coriolis", "wrench")

    def __init__(self) -> None:
        self.q = np.zeros(7)
        self.dq = np.zeros(7)
        self.coriolis = np.zeros(7)
        self.wrench = np.zeros(6)


class TeleopCycle:
    """Ruckig-shaped joint impedance (or position) command, one call per 1 kHz cycle.

    Args:
        stiffness_nm_per_rad, damping_nm_s_per_rad: joint impedance gains K, D (7,).
        mode: ``"cartesian-impedance"`` (torque out, from ``cartesian``), ``"impedance"`` (joint impedance,
            torque out) or ``"position"`` (q_d out).
        max_target_age_s: a target older than this is not extrapolated further (the last one is held).
        limit_scale: fraction of the datasheet velocity/acceleration/jerk limits Ruckig may use.
        cartesian: the :class:`~exoframe_franka.cartesian_torque.CartesianTorque` of the cartesian mode.
    """

    def __init__(self, stiffness_nm_per_rad, damping_nm_s_per_rad, mode: str = "impedance",
                 max_target_age_s: float = 0.004, limit_scale: float = 0.5, cartesian=None) -> None:
        from ruckig import InputParameter, OutputParameter, Ruckig, Synchronization

        if mode not in ("cartesian-impedance", "impedance", "position"):
            raise ValueError(f"mode {mode!r}; allowed: cartesian-impedance, impedance, position")
        if mode == "cartesian-impedance" and cartesian is None:
            raise ValueError("mode 'cartesian-impedance' needs its CartesianTorque (cartesian=...)")
        self.cartesian = cartesian
        if not 0 < limit_scale <= 1:
            raise ValueError(f"limit_scale must be in (0, 1], got {limit_scale}")
        self.K = np.asarray(stiffness_nm_per_rad, dtype=float).copy()
        self.D = np.asarray(damping_nm_s_per_rad, dtype=float).copy()
        if self.K.shape != (7,) or self.D.shape != (7,) or (self.K < 0).any() or (self.D < 0).any():
            raise ValueError("stiffness and damping must be 7 non-negative values each")
        self.mode = mode
        self.max_age = max_target_age_s
        self._otg = Ruckig(7, L.CYCLE_S)
        self._inp = InputParameter(7)
        self._out = OutputParameter(7)
        self._inp.max_velocity = (limit_scale * L.DQ_MAX_RAD_S).tolist()
        self._inp.max_acceleration = (limit_scale * L.DDQ_MAX_RAD_S2).tolist()
        self._inp.max_jerk = (limit_scale * L.DDDQ_MAX_RAD_S3).tolist()
        self._inp.synchronization = Synchronization.No
        self._vmax = limit_scale * L.DQ_MAX_RAD_S
        self._amax = limit_scale * L.DDQ_MAX_RAD_S2
        self.ddq_target = np.zeros(7)
        self._dq_prev_target = np.zeros(7)
        self._ext_v = np.zeros(7)
        self.q_target = np.zeros(7)
        self.dq_target = np.zeros(7)
        self.target_age_s = 0.0
        self.q_d = np.zeros(7)
        self.dq_d = np.zeros(7)
        self.tau = np.zeros(7)
        self._ext = np.zeros(7)
        self.rejected_targets = 0

    def reset(self, q: np.ndarray, dq: np.ndarray | None = None) -> None:
        """Start from the robot's state, with the target at the current position (nothing moves)."""
        dq = np.zeros(7) if dq is None else np.asarray(dq, dtype=float)
        self._inp.current_position = list(map(float, q))
        self._inp.current_velocity = list(map(float, dq))
        self._inp.current_acceleration = [0.0] * 7
        self.q_target[:] = q
        self.dq_target.fill(0.0)
        self.ddq_target.fill(0.0)
        self._dq_prev_target.fill(0.0)
        self.q_d[:] = q
        self.dq_d[:] = dq
        self.target_age_s = 0.0
        if self.cartesian is not None:
            self.cartesian.reset()

    def set_target(self, q_rad: np.ndarray, dq_rad_s: np.ndarray) -> bool:
        """Latest teleop target. Non-finite or out-of-limit targets are rejected (False) and the last kept."""
        if not (np.isfinite(q_rad).all() and np.isfinite(dq_rad_s).all()):
            self.rejected_targets += 1
            return False
        np.clip(q_rad, L.Q_MIN_RAD, L.Q_MAX_RAD, out=self.q_target)
        np.clip(dq_rad_s, -self._vmax, self._vmax, out=self.dq_target)
        if self.target_age_s > 0:
            np.subtract(self.dq_target, self._dq_prev_target, out=self.ddq_target)
            self.ddq_target *= 1.0 / self.target_age_s
            np.clip(self.ddq_target, -self._amax, self._amax, out=self.ddq_target)
        self._dq_prev_target[:] = self.dq_target
        self.target_age_s = 0.0
        return True

    def hold_at(self, q_rad: np.ndarray) -> None:
        """Stop at ``q_rad``: Ruckig brings the reference to rest there within the limits (no extrapolation)."""
        np.clip(q_rad, L.Q_MIN_RAD, L.Q_MAX_RAD, out=self.q_target)
        self.dq_target.fill(0.0)
        self.ddq_target.fill(0.0)
        self._dq_prev_target.fill(0.0)
        self.target_age_s = self.max_age  # treated as stale: approach and stop

    def step(self, state: CycleState) -> None:
        """One 1 kHz cycle: advance Ruckig toward the extrapolated target and compute the command
        (``self.tau`` in impedance mode, ``self.q_d``/``self.dq_d`` always)."""
        inp, out = self._inp, self._out
        if self.target_age_s < self.max_age:
            # extrapolate the target to the end of this cycle (second order)
            age = self.target_age_s + L.CYCLE_S
            np.multiply(self.ddq_target, 0.5 * age, out=self._ext_v)
            self._ext_v += self.dq_target
            np.multiply(self._ext_v, age, out=self._ext)
            self._ext += self.q_target
            np.multiply(self.ddq_target, age, out=self._ext_v)
            self._ext_v += self.dq_target
            np.clip(self._ext_v, -self._vmax, self._vmax, out=self._ext_v)
            inp.target_acceleration = self.ddq_target.tolist()
        else:
            # a stale target (the stream stopped): approach the last target and stop there
            self._ext[:] = self.q_target
            self._ext_v.fill(0.0)
            inp.target_acceleration = [0.0] * 7
        np.clip(self._ext, L.Q_MIN_RAD, L.Q_MAX_RAD, out=self._ext)
        inp.target_position = self._ext.tolist()
        inp.target_velocity = self._ext_v.tolist()
        self._otg.update(inp, out)
        out.pass_to_input(inp)
        self.q_d[:] = out.new_position
        self.dq_d[:] = out.new_velocity
        self.target_age_s += L.CYCLE_S
        if self.mode == "cartesian-impedance":
            # the shared law clamps torque rate and torque (datasheet limits) and repeats its last command
            # on a non-finite input
            self.cartesian.compute(state.q, state.dq, state.coriolis, self.q_d, self.dq_d, self.tau)
        elif self.mode == "impedance":
            np.subtract(self.q_d, state.q, out=self.tau)
            self.tau *= self.K
            self.tau += self.D * (self.dq_d - state.dq)
            self.tau += state.coriolis
            np.clip(self.tau, -L.TAU_MAX_NM, L.TAU_MAX_NM, out=self.tau)
            if not np.isfinite(self.tau).all():
                self.tau.fill(0.0)
