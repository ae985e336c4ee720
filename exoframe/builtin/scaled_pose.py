"""Scaled-pose mapping (eq. 5) with damped Newton-Raphson IK on a pinocchio model of the slave.

Position: the slave target moves by the master's displacement since the latched reference, scaled by s
and rotated into the slave base frame,

    p_r* = p_r0 + R_ms s (p_h - p_h0),

and orientation is passed through relative to the same reference,

    R_r* = R_ms (R_h R_h0^T) R_ms^T R_r0,

so at the instant of :meth:`ScaledPoseMapping.reset` (engage, re-clutch) the target equals the slave's
current pose and the slave never jumps. The reference slave pose is computed from the slave's joints with
the IK model itself, so target and IK agree exactly at engage.
"""

from __future__ import annotations

import time

import numpy as np
from pydantic import Field

from exoframe.ik.arm_model import ArmModel
from exoframe.ik.newton import DampedNewtonIK
from exoframe.ik.rotations import quat_xyzw_to_matrix
from exoframe.kinds.base import PluginConfig
from exoframe.kinds.mapping import Mapping, MappingContext, MappingResult, master_to_slave_rpy
from exoframe.spatial import rpy_to_matrix

Vec3 = list[float]


class BaseRotationConfig(PluginConfig):
    """Settings every pose mapping shares: the position scale and the master-to-slave base rotation."""

    scale: float | None = Field(default=None, gt=0.0, le=10.0,
                                description="position scale s (default: the profile's teleop.scale)")
    master_to_slave_rpy_rad: list[float] | None = Field(
        default=None, min_length=3, max_length=3,
        description="R_ms: master base to slave base, roll-pitch-yaw, rad (default: the profile's "
                    "teleop.master_to_slave_rpy_rad)")


class PoseTargetConfig(BaseRotationConfig):
    """The eq. (5) target: scaled position, and the master's orientation change passed through or not."""

    orientation: bool = Field(default=True, description="pass the master's orientation change through "
                              "(False: keep the slave's orientation at the latched reference)")


class ScaledPoseConfig(PoseTargetConfig):
    """Scaled-pose mapping settings: the eq. (5) target and the Newton-Raphson IK."""

    damping: float = Field(default=1e-3, ge=0.0, description="damped least-squares lambda (m, rad)")
    max_iter: int = Field(default=10, ge=1, le=200, description="Newton iterations per tick at most")
    tol_m: float = Field(default=1e-5, gt=0.0, description="position tolerance for 'reached', m")
    tol_rad: float = Field(default=1e-4, gt=0.0, description="orientation tolerance for 'reached', rad")


class ScaledPoseMapping(Mapping):
    """Eq. (5) scaled pose + warm-started damped Newton-Raphson IK. ``map`` allocates only inside pinocchio."""

    Config = ScaledPoseConfig

    def __init__(self, config: ScaledPoseConfig, context: MappingContext) -> None:
        super().__init__(config, context)
        slave = context.slave
        self.arm = ArmModel.from_slave(slave)
        self.ik = self._make_solver(config)
        self.scale = float(config.scale if config.scale is not None else context.scale)
        if not self.scale > 0:
            raise ValueError(f"scaled-pose: scale must be > 0, got {self.scale}")
        self.dt_s = float(context.dt_s)
        self.R_ms = rpy_to_matrix(master_to_slave_rpy(config, context))
        self._R_ms_s = self.R_ms * self.scale
        n = self.arm.n_dof
        self.p_h0 = np.zeros(3)
        self.R_h0 = np.eye(3)
        self.p_r0 = np.zeros(3)
        self.R_r0 = np.eye(3)
        self._q_prev = np.zeros(n)
        self._p_t = np.zeros(3)
        self._d = np.zeros(3)
        import pinocchio as pin

        self._pin = pin
        self._Q_ms = pin.Quaternion(self.R_ms)
        self._Q_c = pin.Quaternion.Identity()
        self._Q_r0 = pin.Quaternion.Identity()
        self._inv_dt = 1.0 / self.dt_s
        self._latched = False

    def _make_solver(self, config):
        """The IK solver (a subclass may return a different one; it then overrides :meth:`map`)."""
        return DampedNewtonIK(self.arm, orientation=True, damping=config.damping, tol_m=config.tol_m,
                              tol_rad=config.tol_rad, max_iter=config.max_iter)

    # ------------------------------------------------------------------------------------------------
    def reset(self, sample, slave_state) -> None:
        """Latch master pose (p_h0, R_h0) and slave pose (from the slave's joints) as the reference."""
        pin = self._pin
        self.p_h0[:] = sample.ee_pos_m
        quat_xyzw_to_matrix(sample.ee_quat_xyzw, self.R_h0)
        n = self.arm.n_dof
        self._q_prev[:] = slave_state.q_rad[:n]
        p, R = self.arm.fk(self._q_prev)
        self.p_r0[:] = p
        self.R_r0[:] = R
        # p* = d + s R_ms p_h with d = p_r0 - s R_ms p_h0;  R* = R_ms R_h C with C = R_h0^T R_ms^T R_r0
        self._d[:] = self.p_r0 - self._R_ms_s @ self.p_h0
        self._Q_c = pin.Quaternion(self.R_h0.T @ self.R_ms.T @ self.R_r0)
        self._Q_r0 = pin.Quaternion(self.R_r0)
        self._latched = True

    def target(self, sample) -> tuple[np.ndarray, object]:
        """The eq. (5) slave target for ``sample``: (position (3,) m, pinocchio Quaternion) in the slave base."""
        np.dot(self._R_ms_s, sample.ee_pos_m, out=self._p_t)
        self._p_t += self._d
        if self.config.orientation:
            Q_t = self._Q_ms * self._pin.Quaternion(sample.ee_quat_xyzw) * self._Q_c
            Q_t.normalize()
        else:
            Q_t = self._Q_r0
        return self._p_t, Q_t

    def map(self, sample, slave_state, out: MappingResult) -> None:
        """Fill ``out`` with joint targets for ``sample``; warm-started from the previous solution."""
        if not self._latched:
            self.reset(sample, slave_state)
        t0 = time.perf_counter()
        p_t, Q_t = self.target(sample)
        ik = self.ik
        ik.solve(p_t, Q_t.matrix(), self._q_prev, out.q_rad)
        np.subtract(out.q_rad, self._q_prev, out=out.dq_rad_s)
        out.dq_rad_s *= self._inv_dt
        self._q_prev[:] = out.q_rad
        out.target_pos_m[:] = p_t
        out.target_quat_xyzw[:] = Q_t.coeffs()
        out.reached = ik.reached
        out.residual_m = ik.residual_m
        out.residual_rad = ik.residual_rad
        out.solve_us = (time.perf_counter() - t0) * 1e6
