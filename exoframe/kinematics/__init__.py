"""Inverse kinematics on pinocchio models of slave arms: model loading and damped Newton-Raphson."""

from exoframe.kinematics.arm_model import ArmModel
from exoframe.kinematics.newton import DampedNewtonIK
from exoframe.kinematics.rotations import matrix_to_quat_xyzw, quat_xyzw_to_matrix

__all__ = ["ArmModel", "DampedNewtonIK", "quat_xyzw_to_matrix", "matrix_to_quat_xyzw"]
