"""Inverse kinematics on pinocchio models of slave arms: model loading and damped Newton-Raphson."""

from exoframe.ik.arm_model import ArmModel
from exoframe.ik.newton import DampedNewtonIK
from exoframe.ik.rotations import matrix_to_quat_xyzw, quat_xyzw_to_matrix

__all__ = ["ArmModel", "DampedNewtonIK", "quat_xyzw_to_matrix", "matrix_to_quat_xyzw"]
