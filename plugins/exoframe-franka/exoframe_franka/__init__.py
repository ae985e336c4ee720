"""exoframe slave: a real Franka Panda through pylibfranka (1 kHz joint impedance, Ruckig-shaped targets)."""

__version__ = "0.1.0"
