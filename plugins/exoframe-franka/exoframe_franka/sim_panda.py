"""A simulated Panda state stream with libfranka's shape: read a state, write torques (or positions), 1 kHz.

For tests and dry runs without a robot. The arm is gravity-compensated (as libfranka's torque interface is)
and each joint is a rigid inertia with viscous friction, integrated semi-implicitly at 1 kHz. An external
wrench ``external_wrench`` -- the wrench the environment applies ON the robot's end-effector, base frame (a
push on the robot) -- acts through J^T and is reported as ``O_F_ext_hat_K`` with libfranka's documented sign
(``franka/robot_state.h``: "Estimated external wrench (force, torque) acting on stiffness frame, expressed
relative to the base frame. Forces applied by the robot to the environment are positive, while forces applied
by the environment on the robot are negative."), i.e. as ``-external_wrench``.
"""

from __future__ import annotations

import numpy as np

from exoframe_franka import panda_limits as L
from exoframe_franka.cycle import CycleState

#: effective link-side inertias, kg m^2, and viscous friction, N m s/rad (order of the real arm's)
INERTIA = np.array([0.6, 0.6, 0.4, 0.4, 0.06, 0.06, 0.02])
FRICTION = np.array([0.5, 0.5, 0.4, 0.4, 0.1, 0.1, 0.05])


class SimulatedPanda:
    """Joint-space Panda dynamics; :meth:`read_once` and :meth:`write_once` mirror libfranka's active control."""

    def __init__(self, q0_rad=None, jacobian=None) -> None:
        self.state = CycleState()
        self.state.q[:] = L.READY_RAD if q0_rad is None else q0_rad
        self.external_wrench = np.zeros(6)
        self._jacobian = jacobian  # callable q -> (6, 7) base-frame Jacobian, or None (no external wrench)
        self.cycles = 0
        self.max_tau_seen = np.zeros(7)

    def read_once(self) -> CycleState:
        """The state at the current cycle (``wrench``: libfranka's O_F_ext_hat_K, the robot-on-environment sign)."""
        np.negative(self.external_wrench, out=self.state.wrench)
        return self.state

    def write_once(self, tau_nm: np.ndarray | None = None, q_d_rad: np.ndarray | None = None) -> None:
        """Apply one cycle of torque (impedance modes) or track ``q_d_rad`` exactly (position mode); the
        external wrench on the robot adds J^T external_wrench to the joint torques."""
        s = self.state
        if q_d_rad is not None:
            dq_new = (q_d_rad - s.q) / L.CYCLE_S
            s.q[:] = q_d_rad
            s.dq[:] = dq_new
        else:
            if not np.isfinite(tau_nm).all():
                raise ValueError("simulated Panda: non-finite torque command (libfranka would reject it)")
            np.maximum(self.max_tau_seen, np.abs(tau_nm), out=self.max_tau_seen)
            tau = np.clip(tau_nm, -L.TAU_MAX_NM, L.TAU_MAX_NM) - FRICTION * s.dq
            if self._jacobian is not None and self.external_wrench.any():
                tau = tau + self._jacobian(s.q).T @ self.external_wrench
            s.dq += L.CYCLE_S * tau / INERTIA
            s.q += L.CYCLE_S * s.dq
        np.clip(s.q, L.Q_MIN_RAD, L.Q_MAX_RAD, out=s.q)
        self.cycles += 1
