"""Scaled-pose mapping (eq. 5) with damped Newton-Raphson IK on a pinocchio model of the slave.

Position: the slave target moves by the master's displacement since the latched reference, scaled by s
and rotated into the slave base frame,

    p_r* = p_r0 + R_ms s (p_h - p_h0),

and orientation is passed through relative to the same reference,

    R_r* = R_ms (R_h R_h0^T) R_ms^T R_r0,

so at the instant of :meth:`ScaledPoseMapping.reset` (engage, re-clutch) the target equals the slave's
current pose and the slave never jumps. The target, the latch and the joint-rate update are the public
:class:`exoframe.kinds.pose_mapping.PoseMapping`; this module adds the warm-started Newton-Raphson solve.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from exoframe.kinds.base import PluginConfig
from exoframe.kinds.mapping import MappingContext, MappingResult
from exoframe.kinds.pose_mapping import BaseRotationConfig, PoseMapping, PoseMappingConfig
from exoframe.kinematics.arm_model import ArmModel
from exoframe.kinematics.newton import DampedNewtonIK

__all__ = ["BaseRotationConfig", "NewtonIKConfig", "NewtonPoseMapping", "PoseTargetConfig", "ScaledPoseConfig",
           "ScaledPoseMapping"]

#: the eq. (5) target settings (the public :class:`~exoframe.kinds.pose_mapping.PoseMappingConfig`)
PoseTargetConfig = PoseMappingConfig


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


class ScaledPoseConfig(NewtonIKConfig, PoseMappingConfig):
    """Scaled-pose mapping settings: the eq. (5) target and the Newton-Raphson IK."""


class NewtonPoseMapping(PoseMapping):
    """A pose mapping solved by the warm-started damped Newton-Raphson IK (its config has
    :class:`NewtonIKConfig`'s fields). ``map`` allocates only inside pinocchio."""

    def __init__(self, config, context: MappingContext, orient: bool | None = None) -> None:
        super().__init__(config, context, orient)
        self.ik = config.newton_ik(self.arm)

    def solve(self, target_pos_m: np.ndarray, target_rot: np.ndarray, out: MappingResult) -> None:
        """Newton-Raphson from the previous solution towards the target; fills ``out`` in place."""
        ik = self.ik
        ik.solve(target_pos_m, target_rot, self.q_prev_rad, out.q_rad)
        self.advance(out)
        out.reached = ik.reached
        out.residual_m = ik.residual_m
        out.residual_rad = ik.residual_rad


class ScaledPoseMapping(NewtonPoseMapping):
    """Eq. (5) scaled pose + warm-started damped Newton-Raphson IK."""

    Config = ScaledPoseConfig
