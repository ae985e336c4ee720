"""Slave contact force to master force reference: eq. (6) and (7).

    tau_ext,r = J_p,r(q_r)^T F_ext,r      (6)
    F_ref     = lambda_f F_ext,r          (7)

The master station's per-tick form is :func:`feedback_inputs` (compiled; the kernel lives in
:mod:`exoframe._kernels.force_reference`).
"""

from __future__ import annotations

import numpy as np

from exoframe._kernels.force_reference import feedback_inputs

__all__ = ["feedback_inputs", "force_reference", "slave_joint_torque"]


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
