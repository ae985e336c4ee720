"""The operator's exoskeleton model: parametric URDF, D-H kinematics, Lagrangian dynamics."""
