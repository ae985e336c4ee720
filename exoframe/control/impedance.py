"""Master joint impedance with gravity feed-forward: eq. (9) and (16).

    tau_h = G_h(q_h) + K_p (q_d - q_h) + K_d (dq_d - dq_h) + tau_ff

:func:`impedance_torque_into` is the compiled per-tick form (numba, one call, also reports whether the
result is finite; the kernel lives in :mod:`exoframe._kernels.impedance`); :func:`impedance_torque` is the
same for array-style callers.
"""

from __future__ import annotations

import numpy as np

from exoframe._kernels.impedance import impedance_torque_into

__all__ = ["impedance_torque", "impedance_torque_into"]


def impedance_torque(gravity_nm: np.ndarray, kp: np.ndarray, kd: np.ndarray, q_d: np.ndarray,
                     q_h: np.ndarray, dq_d: np.ndarray, dq_h: np.ndarray, tau_ff_nm: np.ndarray,
                     out: np.ndarray) -> np.ndarray:
    """Eq. (16) into ``out`` (7,), N m, with diagonal gains ``kp`` (N m/rad) and ``kd`` (N m s/rad); returns
    ``out``."""
    impedance_torque_into(gravity_nm, kp, kd, q_d, q_h, dq_d, dq_h, tau_ff_nm, out)
    return out
