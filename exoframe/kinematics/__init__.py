"""The shared chain kinematics of slave arms (and the exoskeleton): pinocchio models, the compiled chain, and
damped Newton-Raphson IK. Part of the public plugin surface (the compiled passes behind it are private)."""

from exoframe.kinematics.arm_model import ArmModel
from exoframe.kinematics.chain import ChainPose, chain_from_arm, chain_in_frame
from exoframe.kinematics.newton import DampedNewtonIK
from exoframe.kinematics.rotations import matrix_to_quat_xyzw, quat_xyzw_to_matrix

__all__ = ["ArmModel", "ChainPose", "DampedNewtonIK", "chain_from_arm", "chain_in_frame", "quat_xyzw_to_matrix",
           "matrix_to_quat_xyzw"]
