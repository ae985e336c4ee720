"""The master's desired-force model and the force error: eq. (10) and (11).

    F_des = K_f (p_act - p_0) + C_f (dp_act - dp_0)      (10)
    e_F   = F_ref - F_des                                 (11)

p_act is the master end-effector position f_FK(q_h); p_0 is the paper's "initial pose" (latched at engage
by the strategies unless the control config says the session supplies it).
"""

from __future__ import annotations

import numpy as np


class DesiredForce:
    """Eq. (10)-(11) with 3x3 stiffness ``k_f`` (N/m) and damping ``c_f`` (N s/m)."""

    def __init__(self, k_f_n_per_m, c_f_n_s_per_m) -> None:
        self.k_f = np.array(k_f_n_per_m, dtype=float).reshape(3, 3)
        self.c_f = np.array(c_f_n_s_per_m, dtype=float).reshape(3, 3)
        self._k = tuple(tuple(r) for r in self.k_f.tolist())
        self._c = tuple(tuple(r) for r in self.c_f.tolist())

    def desired(self, p_act_m, dp_act_m_s, p_0_m, dp_0_m_s, out: np.ndarray) -> np.ndarray:
        """Eq. (10) into ``out`` (3,), N (array API, for tests and diagnostics)."""
        out[:] = self.k_f @ (np.asarray(p_act_m) - p_0_m) + self.c_f @ (np.asarray(dp_act_m_s) - dp_0_m_s)
        return out

    def error3(self, f, p, v, p0, v0) -> tuple[float, float, float]:
        """Eq. (11) on 3-sequences of floats (the hot path): e_F = F_ref - F_des, N."""
        d0, d1, d2 = p[0] - p0[0], p[1] - p0[1], p[2] - p0[2]
        w0, w1, w2 = v[0] - v0[0], v[1] - v0[1], v[2] - v0[2]
        (k00, k01, k02), (k10, k11, k12), (k20, k21, k22) = self._k
        (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = self._c
        return (f[0] - (k00 * d0 + k01 * d1 + k02 * d2) - (c00 * w0 + c01 * w1 + c02 * w2),
                f[1] - (k10 * d0 + k11 * d1 + k12 * d2) - (c10 * w0 + c11 * w1 + c12 * w2),
                f[2] - (k20 * d0 + k21 * d1 + k22 * d2) - (c20 * w0 + c21 * w1 + c22 * w2))

    def error(self, f_ref_n, p_act_m, dp_act_m_s, p_0_m, dp_0_m_s, out: np.ndarray) -> np.ndarray:
        """Eq. (11) into ``out`` (3,), N."""
        out[:] = self.error3(*(np.asarray(a, dtype=float).tolist()
                               for a in (f_ref_n, p_act_m, dp_act_m_s, p_0_m, dp_0_m_s)))
        return out
