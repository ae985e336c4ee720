"""Small rotation helpers (quaternions are x, y, z, w; angles in rad)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def rpy_to_matrix(rpy_rad) -> np.ndarray:
    """Rotation matrix of roll-pitch-yaw angles (R = Rz(yaw) Ry(pitch) Rx(roll)), rad."""
    r, p, y = (float(v) for v in rpy_rad)
    return pin.rpy.rpyToMatrix(r, p, y)
