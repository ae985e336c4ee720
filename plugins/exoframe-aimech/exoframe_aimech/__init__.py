"""exoframe-aimech: the AIMech exoskeleton (RobStride RS03 shoulder, DAMIAO DM4340/DM4310 elbow and wrist)
as an exoframe master device over CAN, plus a protocol-faithful motor simulator and bring-up tools."""

__version__ = "0.1.0"
