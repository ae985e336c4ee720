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

from exoframe.builtin.pose_target import PoseTarget, advance_joint_target_entry
from exoframe.kinematics.arm_model import ArmModel
from exoframe.kinematics.newton import DampedNewtonIK
from exoframe.kinematics.rotations import quat_xyzw_to_matrix
from exoframe.kinds.base import PluginConfig
from exoframe.kinds.mapping import Mapping, MappingContext, MappingResult, master_to_slave_rpy
from exoframe.kinematics.rotations import rpy_to_matrix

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


class NewtonIKConfig(PluginConfig):
    """The damped Newton-Raphson IK's settings, shared by the mappings that solve with it."""

    damping: float = Field(default=1e-3, ge=0.0, description="damped least-squares lambda (m, rad)")
    max_iter: int = Field(default=10, ge=1, le=200, description="Newton iterations per tick at most")
    tol_m: float = Field(default=1e-5, gt=0.0, description="position tolerance for 'reached', m")
    tol_rad: float = Field(default=1e-4, gt=0.0, description="orientation tolerance for 'reached', rad")

    def newton_ik(self, arm: ArmModel) -> DampedNewtonIK:
        """The position-and-orientation IK for ``arm`` with these settings."""
        return DampedNewtonIK(arm, orientation=True, damping=self.damping, tol_m=self.tol_m,
                              tol_rad=self.tol_rad, max_iter=self.max_iter)


class ScaledPoseConfig(NewtonIKConfig, PoseTargetConfig):
    """Scaled-pose mapping settings: the eq. (5) target and the Newton-Raphson IK."""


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
        self._pt = PoseTarget(orient=config.orientation)
        self._pt.a[:] = self._R_ms_s
        self._pt.left[:] = self.R_ms
        self._inv_dt = 1.0 / self.dt_s
        self._latched = False

    def _make_solver(self, config):
        """The IK solver (a subclass may return a different one; it then overrides :meth:`map`)."""
        return config.newton_ik(self.arm)

    # ------------------------------------------------------------------------------------------------
    def reset(self, sample, slave_state) -> None:
        """Latch master pose (p_h0, R_h0) and slave pose (from the slave's joints) as the reference."""
        self.p_h0[:] = sample.ee_pos_m
        quat_xyzw_to_matrix(sample.ee_quat_xyzw, self.R_h0)
        n = self.arm.n_dof
        self._q_prev[:] = slave_state.q_rad[:n]
        p, R = self.arm.fk(self._q_prev)
        self.p_r0[:] = p
        self.R_r0[:] = R
        # p* = d + s R_ms p_h with d = p_r0 - s R_ms p_h0;  R* = R_ms R_h C with C = R_h0^T R_ms^T R_r0
        pt = self._pt
        pt.b[:] = self.p_r0 - self._R_ms_s @ self.p_h0
        pt.right[:] = self.R_h0.T @ self.R_ms.T @ self.R_r0
        pt.fixed[:] = self.R_r0
        self._latched = True

    def target(self, sample, out: MappingResult) -> np.ndarray:
        """The eq. (5) slave target for ``sample``, in the slave base: position and quaternion into
        ``out.target_pos_m`` / ``out.target_quat_xyzw``; returns the rotation matrix (3, 3)."""
        self._pt.evaluate(sample.ee_pos_m, sample.ee_quat_xyzw, out.target_pos_m, out.target_quat_xyzw)
        return self._pt.rot

    def map(self, sample, slave_state, out: MappingResult) -> None:
        """Fill ``out`` with joint targets for ``sample``; warm-started from the previous solution."""
        if not self._latched:
            self.reset(sample, slave_state)
        t0 = time.perf_counter()
        rot = self.target(sample, out)
        ik = self.ik
        ik.solve(out.target_pos_m, rot, self._q_prev, out.q_rad)
        advance_joint_target_entry(out.q_rad, self._q_prev, self._inv_dt, out.dq_rad_s)
        out.reached = ik.reached
        out.residual_m = ik.residual_m
        out.residual_rad = ik.residual_rad
        out.solve_us = (time.perf_counter() - t0) * 1e6
