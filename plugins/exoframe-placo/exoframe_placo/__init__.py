"""exoframe mapping: QP inverse kinematics through placo's KinematicsSolver."""

__version__ = "0.1.0"
