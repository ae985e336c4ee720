"""The compliant joint offset dq_ff of eq. (10)-(13), shared by the C2 and C3 strategies.

Per tick: e_F = F_ref - F_des (10, 11) -> virtual compliance dp_ff (12) -> dq_ff = J_p,h^+ dp_ff (13), and
its rate J_p,h^+ d(dp_ff)/dt (the J-dot term is neglected: it is second order in the small offset).
"""

from __future__ import annotations

import math
import struct

import numpy as np

from exoframe.control.config import ControlConfig
from exoframe.control.desired_force import DesiredForce
from exoframe.control.pseudo_inverse import DampedPseudoInverse
from exoframe.control.virtual_compliance import VirtualCompliance
from exoframe.kinds.feedback import FeedbackInput

_ZERO3 = (0.0, 0.0, 0.0)
_PACK9 = struct.Struct("9d")  # 9 floats into / out of our own (3, 3) buffers in one call


class ComplianceOffset:
    """Eq. (10)-(13) without array allocation. After :meth:`update`, ``joint_pair`` (2, n) holds
    scale * [dq_ff (rad), d(dq_ff)/dt (rad/s)] (``dq_ff_rad`` / ``ddq_ff_rad_s`` are views of its rows)
    and, when asked for, ``tau_ff_nm`` (n,) holds J_p,h^T F_ref (eq. 16) from the same numpy product.

    The tick is one scalar pass on Python floats (eq. 10-12, the clipping of dp_ff, the 3x3 inverse of
    eq. 13) between two numpy products: J J^T (3x7 by 7x3) and [F_ref; y_p; y_v] J (3x3 by 3x7), where
    y = scale (J J^T + lambda^2 I)^-1 x. The component objects (``desired_force``, ``compliance``,
    ``pinv``) hold the same state as if their own methods had been called.
    """

    def __init__(self, cfg: ControlConfig, dt_s: float, n: int = 7) -> None:
        self.cfg = cfg
        self.desired_force = DesiredForce(cfg.array("k_f_n_per_m"), cfg.array("c_f_n_s_per_m"))
        self.compliance = VirtualCompliance(cfg.array("m_a_kg"), cfg.array("c_a_n_s_per_m"),
                                            cfg.array("k_a_n_per_m"), dt_s, cfg.delta_p_max_m,
                                            cfg.discretisation)
        self.pinv = DampedPseudoInverse(n, cfg.pinv_sigma_eps, cfg.pinv_lambda_max)
        self.latch_origin = cfg.desired_force_origin == "engage"
        self.p_0 = [0.0, 0.0, 0.0]
        #: last force error e_F (eq. 11), N
        self.e_f = _ZERO3
        # rows: [F_ref or 0, scale y_p, scale y_v] (3, 3) -> products [tau_ff, dq_ff, ddq_ff] (3, n)
        self._rows = np.zeros((3, 3))
        self._prod = np.zeros((3, n))
        self.tau_ff_nm = self._prod[0]
        self.joint_pair = self._prod[1:]
        self.dq_ff_rad = self._prod[1]
        self.ddq_ff_rad_s = self._prod[2]
        self._latched = False
        self._jac_src = self._jac_t = None
        self._axes = sum(self.compliance._axes, ())  # the decoupled ZOH coefficients, one flat tuple
        self._eps2 = self.pinv.sigma_eps * self.pinv.sigma_eps
        k_f, c_f = self.desired_force._k, self.desired_force._c
        #: K_f, C_f diagonal: the off-diagonal products are exact zeros and are skipped
        self._kc_diag = (all(k_f[i][j] == 0.0 and c_f[i][j] == 0.0 for i in range(3) for j in range(3) if i != j))
        self._kc = (k_f[0][0], k_f[1][1], k_f[2][2], c_f[0][0], c_f[1][1], c_f[2][2])

    def reset(self) -> None:
        """Zero the filter and forget the latched p_0 (it is re-latched on the next update)."""
        self.compliance.reset()
        self._prod.fill(0.0)
        self._latched = False

    def update(self, inp: FeedbackInput, scale: float = 1.0, f_ref=None, tau: bool = False) -> None:
        """One tick of eq. (10)-(13) from ``inp``; the joint offsets are multiplied by ``scale``.

        ``f_ref``: F_ref as three floats when the caller already has them (else read from ``inp``).
        ``tau``: also fill ``tau_ff_nm`` = J_p,h^T F_ref (else it is zero)."""
        f0, f1, f2 = f_ref if f_ref is not None else inp.f_ref_n.tolist()
        pa0, pa1, pa2 = inp.p_act_m.tolist()
        w0, w1, w2 = inp.dp_act_m_s.tolist()
        if self.latch_origin:
            p_0 = self.p_0
            if not self._latched:
                p_0[0], p_0[1], p_0[2] = pa0, pa1, pa2
                self._latched = True
            q0, q1, q2 = p_0
        else:
            q0, q1, q2 = inp.p_0_m.tolist()
            v0, v1, v2 = inp.dp_0_m_s.tolist()
            w0, w1, w2 = w0 - v0, w1 - v1, w2 - v2
        # eq. (10)-(11): e_F = F_ref - K_f (p_act - p_0) - C_f (dp_act - dp_0)
        d0, d1, d2 = pa0 - q0, pa1 - q1, pa2 - q2
        if self._kc_diag:
            k00, k11, k22, c00, c11, c22 = self._kc
            e0 = f0 - k00 * d0 - c00 * w0
            e1 = f1 - k11 * d1 - c11 * w1
            e2 = f2 - k22 * d2 - c22 * w2
        else:
            (k00, k01, k02), (k10, k11, k12), (k20, k21, k22) = self.desired_force._k
            (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = self.desired_force._c
            e0 = f0 - (k00 * d0 + k01 * d1 + k02 * d2) - (c00 * w0 + c01 * w1 + c02 * w2)
            e1 = f1 - (k10 * d0 + k11 * d1 + k12 * d2) - (c10 * w0 + c11 * w1 + c12 * w2)
            e2 = f2 - (k20 * d0 + k21 * d1 + k22 * d2) - (c20 * w0 + c21 * w1 + c22 * w2)
        self.e_f = (e0, e1, e2)
        # eq. (12): the virtual compliance (VirtualCompliance.step3, inlined)
        vc = self.compliance
        x = vc.x
        if vc.decoupled:  # three independent 2x2 systems
            a11, a12, a21, a22, b1, b2, c11, c12, c21, c22, g1, g2, h11, h12, h21, h22, i1, i2 = self._axes
            p0, p1, p2, v0, v1, v2 = x
            p0, v0 = a11 * p0 + a12 * v0 + b1 * e0, a21 * p0 + a22 * v0 + b2 * e0
            p1, v1 = c11 * p1 + c12 * v1 + g1 * e1, c21 * p1 + c22 * v1 + g2 * e1
            p2, v2 = h11 * p2 + h12 * v2 + i1 * e2, h21 * p2 + h22 * v2 + i2 * e2
            norm = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
            lim = vc.delta_p_max_m
            vc.clipped = clipped = norm > lim
            if clipped:  # the bound and anti-windup of VirtualCompliance.step3
                k = lim / norm
                p0, p1, p2 = p0 * k, p1 * k, p2 * k
                outward = (v0 * p0 + v1 * p1 + v2 * p2) / lim  # along the unit normal p / lim
                if outward > 0.0:
                    c = outward / lim
                    v0 -= p0 * c
                    v1 -= p1 * c
                    v2 -= p2 * c
            x[:] = (p0, p1, p2, v0, v1, v2)
        else:
            vc.step3(e0, e1, e2)  # the coupled 6x9 product, with the bound applied
            p0, p1, p2, v0, v1, v2 = x
        # eq. (13): (J J^T + lambda^2 I)^-1 (DampedPseudoInverse.update, fast branch inlined)
        jac = inp.jac_p
        pinv = self.pinv
        pinv._jac = jac
        jjt = pinv.jjt
        if jac is not self._jac_src:  # the transposed view is cached per Jacobian array (no dispatch, no view per tick)
            self._jac_src, self._jac_t = jac, jac.T
        jac.dot(self._jac_t, jjt)  # ndarray.dot: the same product as np.dot without __array_function__ dispatch
        m00, m01, m02, _, m11, m12, _, _, m22 = _PACK9.unpack_from(jjt)
        n00 = m11 * m22 - m12 * m12
        n01 = m02 * m12 - m01 * m22
        n02 = m01 * m12 - m02 * m11
        det = m00 * n00 + m01 * n01 + m02 * n02
        tr = m00 + m11 + m22
        bound = 4.0 * det / (tr * tr) if tr > 0.0 else 0.0
        if bound >= self._eps2:
            pinv.sigma_min = math.sqrt(bound)
            pinv.damping_sq = 0.0
            s = 1.0 / det
            pinv._inv = inv = (n00 * s, n01 * s, n02 * s, (m00 * m22 - m02 * m02) * s,
                               (m01 * m02 - m00 * m12) * s, (m00 * m11 - m01 * m01) * s)
        else:
            pinv._factor_damped(m00, m01, m02, m11, m12, m22)
            inv = pinv._inv
        i00, i01, i02, i11, i12, i22 = inv
        # rows [F_ref, y_p, y_v] (DampedPseudoInverse.apply_pair, inlined), then one product with J
        a0, a1, a2 = p0 * scale, p1 * scale, p2 * scale
        b0, b1, b2 = v0 * scale, v1 * scale, v2 * scale
        if not tau:
            f0 = f1 = f2 = 0.0
        _PACK9.pack_into(self._rows, 0, f0, f1, f2,
                         i00 * a0 + i01 * a1 + i02 * a2, i01 * a0 + i11 * a1 + i12 * a2, i02 * a0 + i12 * a1 + i22 * a2,
                         i00 * b0 + i01 * b1 + i02 * b2, i01 * b0 + i11 * b1 + i12 * b2, i02 * b0 + i12 * b1 + i22 * b2)
        self._rows.dot(jac, self._prod)


def force_reflection_torque(jac_p: np.ndarray, f_ref_n: np.ndarray, out: np.ndarray) -> np.ndarray:
    """tau_ff = J_p,h(q_h)^T F_ref (the force-rendering torque of eq. 16), N m, into ``out`` (n,)."""
    np.dot(f_ref_n, jac_p, out=out)
    return out
