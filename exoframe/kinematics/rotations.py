"""Rotation conversions: quaternion (x, y, z, w) <-> rotation matrix into preallocated arrays, and
roll-pitch-yaw angles to a matrix.

The two quaternion conversions are defined in :mod:`exoframe._kernels.rotations`, beside the compiled twins
the compiled passes use (one source for both: they are the same Python functions handed to numba); they are
plain Python functions here, importable from this module.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from exoframe._kernels.rotations import matrix_to_quat_xyzw, quat_xyzw_to_matrix

__all__ = ["matrix_to_quat_xyzw", "quat_xyzw_to_matrix", "rpy_to_matrix"]


def rpy_to_matrix(rpy_rad) -> np.ndarray:
    """Rotation matrix of roll-pitch-yaw angles (R = Rz(yaw) Ry(pitch) Rx(roll)), rad."""
    r, p, y = (float(v) for v in rpy_rad)
    return pin.rpy.rpyToMatrix(r, p, y)
