"""Slave-side control shared by every torque-controlled slave plugin (public surface).

:class:`CartesianImpedance` is the one Cartesian impedance law; its gains are an :class:`ImpedanceConfig`
(:mod:`exoframe.slave_control.impedance`). :class:`ImpedanceDrive` is the engine-independent half of a
slave's impedance mode around it: the target, the buffers, the start; an engine subclasses it with its own
measurement (:mod:`exoframe.slave_control.drive`). Each module's ``__all__`` is the package's.
"""

from exoframe.slave_control import drive, impedance
from exoframe.slave_control.drive import *  # noqa: F403 - the modules' __all__ are the package's names
from exoframe.slave_control.impedance import *  # noqa: F403

__all__ = [*impedance.__all__, *drive.__all__]
