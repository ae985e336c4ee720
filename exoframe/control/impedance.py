"""Master joint impedance with gravity feed-forward: eq. (9) and (16).

    tau_h = G_h(q_h) + K_p (q_d - q_h) + K_d (dq_d - dq_h) + tau_ff

:func:`impedance_torque_into` is the compiled per-tick form (numba, one call, also reports whether the
result is finite); :func:`impedance_torque` is the same for array-style callers.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from exoframe._kernels.common import F1


@nb.njit(nb.boolean(F1, F1, F1, F1, F1, F1, F1, F1, F1), cache=True, nogil=True, boundscheck=False)
def impedance_torque_into(gravity_nm, kp, kd, q_d, q_h, dq_d, dq_h, tau_ff_nm, out):
    """Eq. (16) into ``out`` (n,), N m, diagonal gains ``kp`` (N m/rad), ``kd`` (N m s/rad); False if any
    entry is not finite (NaN/Inf from an input or a strategy)."""
    ok = True
    for i in range(out.shape[0]):
        t = gravity_nm[i] + kp[i] * (q_d[i] - q_h[i]) + kd[i] * (dq_d[i] - dq_h[i]) + tau_ff_nm[i]
        out[i] = t
        if not math.isfinite(t):
            ok = False
    return ok


def impedance_torque(gravity_nm: np.ndarray, kp: np.ndarray, kd: np.ndarray, q_d: np.ndarray,
                     q_h: np.ndarray, dq_d: np.ndarray, dq_h: np.ndarray, tau_ff_nm: np.ndarray,
                     out: np.ndarray) -> np.ndarray:
    """Eq. (16) into ``out`` (7,), N m, with diagonal gains ``kp`` (N m/rad) and ``kd`` (N m s/rad); returns
    ``out``."""
    impedance_torque_into(gravity_nm, kp, kd, q_d, q_h, dq_d, dq_h, tau_ff_nm, out)
    return out
