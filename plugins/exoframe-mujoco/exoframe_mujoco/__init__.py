"""exoframe slave robots simulated in MuJoCo (Panda, KUKA iiwa, xArm), headless."""

__version__ = "0.1.0"
