"""The Lyapunov function of the master PD law (eq. 17) and its derivative (eq. 19).

    V    = 1/2 de^T M_h(q_h) de + 1/2 e^T K_p e,     e = q_d - q_h, de = dq_d - dq_h    (17)
    dV/dt = -de^T K_d de   (gravity cancelled, constant q_d, Mdot - 2C skew-symmetric)  (19)
"""

from __future__ import annotations

import numpy as np


def lyapunov_energy(mass_matrix: np.ndarray, e_rad: np.ndarray, de_rad_s: np.ndarray, kp: np.ndarray) -> float:
    """Eq. (17), J. ``kp`` is the diagonal of K_p (N m/rad) or the full matrix."""
    kp_e = kp * e_rad if np.ndim(kp) == 1 else kp @ e_rad
    return float(0.5 * de_rad_s @ mass_matrix @ de_rad_s + 0.5 * e_rad @ kp_e)


def lyapunov_rate(de_rad_s: np.ndarray, kd: np.ndarray) -> float:
    """Eq. (19), W: -de^T K_d de. ``kd`` is the diagonal of K_d (N m s/rad) or the full matrix."""
    kd_de = kd * de_rad_s if np.ndim(kd) == 1 else kd @ de_rad_s
    return float(-de_rad_s @ kd_de)
