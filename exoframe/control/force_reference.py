"""Slave contact force to master force reference: eq. (6) and (7).

    tau_ext,r = J_p,r(q_r)^T F_ext,r      (6)
    F_ref     = lambda_f F_ext,r          (7)
"""

from __future__ import annotations

import numba as nb
import numpy as np

from exoframe._kernels.common import F1, F2, U1


def force_reference(lambda_f: float, f_ext_n: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Eq. (7): ``out`` (3,) = lambda_f * F_ext,r (N). A NaN estimate gives a zero reference (no feedback)."""
    np.multiply(f_ext_n, lambda_f, out=out)
    if not np.isfinite(out).all():
        out.fill(0.0)
    return out


def slave_joint_torque(jac_p_r: np.ndarray, f_ext_n: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Eq. (6): ``out`` (n,) = J_p,r^T F_ext,r, N m, from the slave's positional Jacobian (3, n), m/rad."""
    np.dot(f_ext_n, jac_p_r, out=out)  # f^T J == (J^T f)^T without forming the transpose
    return out


@nb.njit(nb.void(F2, F1, F1, U1, nb.float64, nb.boolean, F1), cache=True, nogil=True, boundscheck=False)
def feedback_inputs(jac_p, dq_h, dp_act_out, wrench, lambda_f, valid, f_ref_out):
    """Per tick on the master, compiled: dp_act = J_p,h dq_h (m/s), and eq. (7) F_ref = lambda_f F_ext,r (N)
    from the slave's wrench (already in the exo base frame), or zero when the wrench is not ``valid``."""
    for k in range(3):
        s = 0.0
        for i in range(dq_h.shape[0]):
            s += jac_p[k, i] * dq_h[i]
        dp_act_out[k] = s
        f_ref_out[k] = lambda_f * wrench[k] if valid else 0.0
