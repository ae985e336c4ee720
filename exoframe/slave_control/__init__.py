"""Slave-side control shared by every torque-controlled slave plugin (public surface).

:class:`CartesianImpedance` is the one Cartesian impedance law; its gains are an :class:`ImpedanceConfig`.
"""

from exoframe.slave_control.impedance import (
    PANDA_TORQUE_MAX_NM,
    PANDA_TORQUE_RATE_MAX_NM_S,
    STATUS_NONFINITE,
    STATUS_OK,
    STATUS_RATE_LIMITED,
    STATUS_SINGULAR,
    STATUS_TORQUE_LIMITED,
    CartesianImpedance,
    ImpedanceConfig,
    limit_torque,
    nullspace_project,
    pose_error,
)

__all__ = [
    "PANDA_TORQUE_MAX_NM",
    "PANDA_TORQUE_RATE_MAX_NM_S",
    "STATUS_NONFINITE",
    "STATUS_OK",
    "STATUS_RATE_LIMITED",
    "STATUS_SINGULAR",
    "STATUS_TORQUE_LIMITED",
    "CartesianImpedance",
    "ImpedanceConfig",
    "limit_torque",
    "nullspace_project",
    "pose_error",
]
