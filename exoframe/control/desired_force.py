"""The master's desired-force model and the force error: eq. (10) and (11).

    F_des = K_f (p_act - p_0) + C_f (dp_act - dp_0)      (10)
    e_F   = F_ref - F_des                                 (11)

p_act is the master end-effector position f_FK(q_h); p_0 is the paper's "initial pose" (latched at engage
by the strategies unless the control config says the session supplies it).
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable


def stacked_gains(k_f_n_per_m, c_f_n_s_per_m) -> np.ndarray:
    """[K_f | C_f] (3, 6) from the two 3x3 matrices (N/m, N s/m): the layout :func:`force_error3` reads."""
    return np.hstack([np.asarray(k_f_n_per_m, dtype=float).reshape(3, 3),
                      np.asarray(c_f_n_s_per_m, dtype=float).reshape(3, 3)])


@register_jitable  # plain Python here; called compiled by the C2/C3 tick
def force_error3(kc, r, f, p, v, p0, v0) -> tuple:
    """Eq. (11), e_F = F_ref - K_f (p - p0) - C_f (v - v0) (N), as three floats; ``kc[r:r + 3, :6]`` holds
    [K_f | C_f] (see :func:`stacked_gains`), ``f`` (N), ``p``/``p0`` (m), ``v``/``v0`` (m/s) are 3-vectors."""
    d0, d1, d2 = p[0] - p0[0], p[1] - p0[1], p[2] - p0[2]
    w0, w1, w2 = v[0] - v0[0], v[1] - v0[1], v[2] - v0[2]
    r1, r2 = r + 1, r + 2
    return (f[0] - (kc[r, 0] * d0 + kc[r, 1] * d1 + kc[r, 2] * d2) - (kc[r, 3] * w0 + kc[r, 4] * w1 + kc[r, 5] * w2),
            f[1] - (kc[r1, 0] * d0 + kc[r1, 1] * d1 + kc[r1, 2] * d2)
            - (kc[r1, 3] * w0 + kc[r1, 4] * w1 + kc[r1, 5] * w2),
            f[2] - (kc[r2, 0] * d0 + kc[r2, 1] * d1 + kc[r2, 2] * d2)
            - (kc[r2, 3] * w0 + kc[r2, 4] * w1 + kc[r2, 5] * w2))
