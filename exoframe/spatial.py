"""Small rotation helpers (quaternions are x, y, z, w; angles in rad)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def rpy_to_matrix(rpy_rad) -> np.ndarray:
    """Rotation matrix of roll-pitch-yaw angles (R = Rz(yaw) Ry(pitch) Rx(roll)), rad."""
    r, p, y = (float(v) for v in rpy_rad)
    return pin.rpy.rpyToMatrix(r, p, y)


def quat_to_matrix(q_xyzw) -> np.ndarray:
    """Rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = (float(v) for v in q_xyzw)
    return pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()


def matrix_to_quat(R: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of rotation matrix ``R``."""
    q = pin.Quaternion(R)
    out = np.empty(4) if out is None else out
    out[0], out[1], out[2], out[3] = q.x, q.y, q.z, q.w
    return out


def rotation_angle_rad(R: np.ndarray) -> float:
    """Angle of rotation ``R``, rad (0..pi)."""
    return float(np.arccos(np.clip((np.trace(R) - 1.0) * 0.5, -1.0, 1.0)))
