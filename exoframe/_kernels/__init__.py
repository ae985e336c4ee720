"""The compiled (numba) per-tick passes: private, nothing outside the library imports them.

Each module is named after the public module it serves and holds that module's passes, with the names of
the rows and entries of the arrays they share (module constants, which numba compiles as constants):

* ``master_envelope``, ``sensor_check``, ``jam``, ``slave_filter``, ``slave_kinematics`` -- :mod:`exoframe.safety`;
* ``exo_model`` -- :mod:`exoframe.exo.model` (handle frame, position IK, arm-length extensions);
* ``chain``, ``newton``, ``rotations`` -- :mod:`exoframe.kinematics` (``chain``, ``newton``, ``rotations``);
* ``slave_station`` -- :mod:`exoframe.runtime.slave`;
* ``trace_row`` -- :mod:`exoframe.runtime.trace` (the tick's values gathered into the trace's row);
* ``common`` -- the argument types, :func:`~exoframe._kernels.common.entry` and helpers they share.

Plugins use the public helpers instead (e.g. :class:`exoframe.kinematics.ChainPose`).
"""

from exoframe._kernels.cache_load import install as _install_cache_load

_install_cache_load()  # the passes' cache loads without numba's full refresh (exoframe._kernels.cache_load)
