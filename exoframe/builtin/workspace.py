"""Workspace-based mapping (paper Fig. 7): master workspace -> slave workspace, with clutch indexing.

The master's end-effector position p_h (exoskeleton base frame) maps into the slave base frame as

    W(p_h) = t_ms + s R_ms p_h                         (base rotation R_ms, offset t_ms, scale s)
    p*     = W(p_h) + delta                             (delta: the clutch index offset)

Orientation (``orientation``): ``"off"`` keeps the slave's orientation at engage; ``"relative"`` passes the
master's rotation since engage through (as eq. 5); ``"absolute"`` maps R* = D R_ms R_h R_off with a fixed
tool offset R_off and an index rotation D.

Clutch (indexing): every :meth:`reset` - which the slave station calls at engage and at each re-engage
after the clutch was released - re-latches ``delta`` (and D) so that the target equals the slave's current
pose: the operator can reposition the arm while released and the slave never jumps. With
``index_on_engage = false`` the map is absolute (delta = 0, D = I) and the first target may be far away; the
slave-side safety layer then limits the approach speed.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from exoframe.builtin.scaled_pose import NewtonIKConfig, NewtonPoseMapping
from exoframe.kinds.mapping import MappingContext
from exoframe.kinds.pose_mapping import BaseRotationConfig, PoseTarget
from exoframe.kinematics.rotations import rpy_to_matrix


class WorkspaceConfig(NewtonIKConfig, BaseRotationConfig):
    """Workspace mapping settings."""

    offset_m: list[float] = Field(default=[0.0, 0.0, 0.0], min_length=3, max_length=3,
                                  description="t_ms: master base origin in the slave base frame, m")
    orientation: Literal["off", "relative", "absolute"] = Field(
        default="relative", description="how the master's orientation drives the slave's")
    tool_offset_rpy_rad: list[float] = Field(default=[0.0, 0.0, 0.0], min_length=3, max_length=3,
                                             description="R_off for 'absolute' orientation, roll-pitch-yaw, rad")
    index_on_engage: bool = Field(default=True, description="clutch indexing: re-latch the offset at every "
                                  "engage so the slave never jumps (false: absolute workspace map)")


class WorkspaceMapping(NewtonPoseMapping):
    """Fig. 7 workspace mapping + clutch indexing, solved with the damped Newton-Raphson IK."""

    Config = WorkspaceConfig

    def __init__(self, config: WorkspaceConfig, context: MappingContext) -> None:
        # p* = s R_ms p_h + (t_ms + delta);  R* = L R_h Rr with L = D R_ms (absolute) or R_ms (relative), and
        # Rr = R_off (absolute) or R_h0^T R_ms^T R_r0 (relative); R* = R_r0 when orientation is off
        super().__init__(config, context, orient=config.orientation != "off")
        self.t_ms = np.array(config.offset_m, dtype=float)
        self._sR = self._R_ms_s
        self.R_off = rpy_to_matrix(config.tool_offset_rpy_rad)
        self.delta_m = np.zeros(3)

    def workspace_point(self, p_h_m: np.ndarray) -> np.ndarray:
        """W(p_h) = t_ms + s R_ms p_h, the un-indexed workspace image of a master position (allocates)."""
        return self.t_ms + self._sR @ np.asarray(p_h_m, dtype=float)

    def latch_target(self, pt: PoseTarget) -> None:
        """Clutch engage: re-latch the index so the target equals the slave's current pose."""
        p_r, R_r, R_h = self.p_r0, self.R_r0, self.R_h0
        mode = self.config.orientation
        if self.config.index_on_engage:
            self.delta_m[:] = p_r - self.workspace_point(self.p_h0)
        else:
            self.delta_m.fill(0.0)
        pt.b[:] = self.t_ms + self.delta_m
        pt.fixed[:] = R_r
        if mode == "relative":
            pt.left[:] = self.R_ms
            pt.right[:] = R_h.T @ self.R_ms.T @ R_r
        elif mode == "absolute":
            D = R_r @ (self.R_ms @ R_h @ self.R_off).T if self.config.index_on_engage else np.eye(3)
            pt.left[:] = D @ self.R_ms
            pt.right[:] = self.R_off
