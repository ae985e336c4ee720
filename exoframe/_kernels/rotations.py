"""Quaternion (x, y, z, w) <-> rotation matrix conversions that write into preallocated arrays, as plain
Python functions (public through :mod:`exoframe.kinematics.rotations`) and compiled (numba, the ``*_c``
twins) for use inside the compiled passes: the same functions handed to ``njit``, so there is one source.

They live here, not in the public module, so that the compiled passes can use them without importing the
public :mod:`exoframe.kinematics` package (whose ``__init__`` imports those passes).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np


def quat_xyzw_to_matrix(q: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Fill ``out`` (3, 3) with the rotation of unit quaternion ``q`` = (x, y, z, w); returns ``out``.

    ``q`` is normalised on the fly, so a slightly denormalised input still gives a rotation.
    """
    x, y, z, w = float(q[0]), float(q[1]), float(q[2]), float(q[3])
    n = x * x + y * y + z * z + w * w
    s = 2.0 / n if n > 0.0 else 0.0
    xx, yy, zz = x * x * s, y * y * s, z * z * s
    xy, xz, yz = x * y * s, x * z * s, y * z * s
    wx, wy, wz = w * x * s, w * y * s, w * z * s
    out[0, 0] = 1.0 - yy - zz
    out[0, 1] = xy - wz
    out[0, 2] = xz + wy
    out[1, 0] = xy + wz
    out[1, 1] = 1.0 - xx - zz
    out[1, 2] = yz - wx
    out[2, 0] = xz - wy
    out[2, 1] = yz + wx
    out[2, 2] = 1.0 - xx - yy
    return out


def matrix_to_quat_xyzw(m: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Fill ``out`` (4,) with the unit quaternion (x, y, z, w, w >= 0) of rotation matrix ``m``."""
    m00, m11, m22 = float(m[0, 0]), float(m[1, 1]), float(m[2, 2])
    tr = m00 + m11 + m22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x, y, z = 0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        w, x, y, z = (m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        w, x, y, z = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        w, x, y, z = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    out[0], out[1], out[2], out[3] = x, y, z, w
    return out


#: :func:`matrix_to_quat_xyzw` / :func:`quat_xyzw_to_matrix` compiled (types inferred from the calling pass)
matrix_to_quat_xyzw_c = nb.njit(cache=True, nogil=True)(matrix_to_quat_xyzw)
quat_xyzw_to_matrix_c = nb.njit(cache=True, nogil=True)(quat_xyzw_to_matrix)
