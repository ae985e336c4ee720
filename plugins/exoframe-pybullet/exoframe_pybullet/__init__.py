"""exoframe slave robots simulated in pybullet (Panda, KUKA iiwa, xArm)."""

__version__ = "0.1.0"
