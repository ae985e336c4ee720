"""Damped pseudo-inverse of the master's positional Jacobian for eq. (13): dq_ff = J_p,h^+ dp_ff.

    J^+ = J^T (J J^T + lambda^2 I)^-1,
    lambda^2 = 0                                          if sigma_min >= eps
             = lambda_max^2 (1 - (sigma_min / eps)^2)     otherwise

(the singular-region damping of Maciejewski & Klein / Chiaverini). Away from singularities it is the exact
Moore-Penrose pseudo-inverse; near them the joint offsets stay bounded by |dp| / (2 lambda). sigma_min is
the square root of the smallest eigenvalue of the 3x3 J J^T, found in closed form (no SVD per tick).
"""

from __future__ import annotations

import math

import numpy as np
from numba.extending import register_jitable


def smallest_eigenvalue_sym3(a: np.ndarray) -> float:
    """Smallest eigenvalue of a symmetric 3x3 matrix, closed form (trigonometric solution of the cubic)."""
    (a00, a01, a02), (_, a11, a12), (_, _, a22) = a.tolist()
    return _smallest_eig(a00, a01, a02, a11, a12, a22)


@register_jitable  # plain Python here; callable from compiled code too
def _smallest_eig(a00: float, a01: float, a02: float, a11: float, a12: float, a22: float) -> float:
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    q = (a00 + a11 + a22) / 3.0
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * p1
    if p2 <= 1e-300 * (1.0 + q * q):  # a multiple of the identity
        return q
    p = math.sqrt(p2 / 6.0)
    # det(B / p) / 2, clamped to [-1, 1] against round-off
    det_b = b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02) + a02 * (a01 * a12 - b11 * a02)
    r = det_b / (2.0 * p * p * p)
    r = -1.0 if r < -1.0 else (1.0 if r > 1.0 else r)
    return q + 2.0 * p * math.cos(math.acos(r) / 3.0 + 2.0 * math.pi / 3.0)


@register_jitable
def damped_inverse_sym3(m00: float, m01: float, m02: float, m11: float, m12: float, m22: float,
                        sigma_eps: float, lambda_max: float) -> tuple:
    """The damping rule and (J J^T + lambda^2 I)^-1 from the upper triangle of J J^T (3x3, symmetric).

    Returns (sigma_min, lambda^2, i00, i01, i02, i11, i12, i22), the last six the upper triangle of the
    inverse. ``sigma_min`` is exact whenever damping is active; when the cheap bound
    lambda_min >= det / (lambda_mid lambda_max) >= 4 det / trace^2 already proves sigma_min >= eps (no
    damping) it is that lower bound. Plain floats in and out; the compiled C2/C3 tick
    (:mod:`exoframe._kernels.compliance_offset`) calls it compiled.
    """
    c00 = m11 * m22 - m12 * m12
    c01 = m02 * m12 - m01 * m22
    c02 = m01 * m12 - m02 * m11
    det = m00 * c00 + m01 * c01 + m02 * c02
    tr = m00 + m11 + m22
    bound = 4.0 * det / (tr * tr) if tr > 0.0 else 0.0
    if bound >= sigma_eps * sigma_eps:
        s = 1.0 / det
        return (math.sqrt(bound), 0.0, c00 * s, c01 * s, c02 * s, (m00 * m22 - m02 * m02) * s,
                (m01 * m02 - m00 * m12) * s, (m00 * m11 - m01 * m01) * s)
    lam_min = _smallest_eig(m00, m01, m02, m11, m12, m22)
    sigma = math.sqrt(lam_min) if lam_min > 0.0 else 0.0
    ratio = sigma / sigma_eps
    lm2 = lambda_max * lambda_max
    d = 0.0 if ratio >= 1.0 else lm2 * (1.0 - ratio * ratio)
    for _attempt in range(2):
        a, e, i = m00 + d, m11 + d, m22 + d
        c00 = e * i - m12 * m12  # symmetric adjugate
        c01 = m02 * m12 - m01 * i
        c02 = m01 * m12 - m02 * e
        det = a * c00 + m01 * c01 + m02 * c02
        if det > 1e-300:
            break
        d = lm2  # only for a (near) zero Jacobian the rule left undamped: damp fully
    s = 1.0 / det
    return (sigma, d, c00 * s, c01 * s, c02 * s, (a * i - m02 * m02) * s, (m01 * m02 - a * m12) * s,
            (a * e - m01 * m01) * s)
