"""exoframe: exoskeleton-based teleoperation of robot arms.

Two stations (master: the operator's exoskeleton; slave: the robot) joined by a link that carries only
:class:`~exoframe.messages.MasterSample` and :class:`~exoframe.messages.SlaveReport`. Devices, robots,
mappings and force-feedback strategies are plugins found through entry points (see :mod:`exoframe.registry`).
"""

__version__ = "0.1.0"
