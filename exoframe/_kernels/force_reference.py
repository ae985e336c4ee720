"""The compiled (numba) per-tick pass that :mod:`exoframe.control.force_reference` serves: J dq and eq. (7)."""

from __future__ import annotations

import numba as nb

from exoframe._kernels.common import F1, F2, U1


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
