"""The compiled (numba) eq. (16) that :mod:`exoframe.control.impedance` serves: the master's joint torque."""

from __future__ import annotations

import math

import numba as nb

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
