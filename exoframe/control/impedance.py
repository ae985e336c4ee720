"""Master joint impedance with gravity feed-forward: eq. (9) and (16).

    tau_h = G_h(q_h) + K_p (q_d - q_h) + K_d (dq_d - dq_h) + tau_ff
"""

from __future__ import annotations

import numpy as np


def impedance_torque(gravity_nm: np.ndarray, kp: np.ndarray, kd: np.ndarray, q_d: np.ndarray,
                     q_h: np.ndarray, dq_d: np.ndarray, dq_h: np.ndarray, tau_ff_nm: np.ndarray,
                     out: np.ndarray, tmp: np.ndarray) -> np.ndarray:
    """Eq. (16) into ``out`` (7,), N m, with diagonal gains ``kp`` (N m/rad) and ``kd`` (N m s/rad).

    ``tmp`` is a preallocated (7,) scratch array; nothing is allocated.
    """
    np.subtract(q_d, q_h, out=out)
    np.multiply(kp, out, out=out)
    np.subtract(dq_d, dq_h, out=tmp)
    np.multiply(kd, tmp, out=tmp)
    out += tmp
    out += gravity_nm
    out += tau_ff_nm
    return out
