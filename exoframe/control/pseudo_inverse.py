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
    damping) it is that lower bound. Plain floats in and out: :class:`DampedPseudoInverse` calls it, and the
    compiled C2/C3 tick (:mod:`exoframe.control.compliance_tick`) calls it compiled.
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


class DampedPseudoInverse:
    """Applies J_p,h^+ (damped near singularities) to 3-vectors without allocating arrays.

    Call :meth:`update` with the tick's Jacobian (3, n), then :meth:`apply` / :meth:`apply_pair`.

    Args:
        n: number of joints.
        sigma_eps: singular-value threshold eps below which damping starts, m/rad.
        lambda_max: damping at an exact singularity, m/rad (> 0, so the solve never fails).
    """

    def __init__(self, n: int, sigma_eps: float, lambda_max: float) -> None:
        if not sigma_eps > 0 or not lambda_max > 0:
            raise ValueError(f"sigma_eps and lambda_max must be > 0, got {sigma_eps}, {lambda_max}")
        self.n = n
        self.sigma_eps = float(sigma_eps)
        self.lambda_max = float(lambda_max)
        self.jjt = np.zeros((3, 3))
        #: last damping lambda^2 and smallest singular value of J
        self.damping_sq = 0.0
        self.sigma_min = 0.0
        self._inv = (0.0,) * 6  # upper triangle of (J J^T + lambda^2 I)^-1
        self._jac = np.zeros((3, n))
        self._rows = np.zeros((2, 3))
        self._rows_flat = self._rows.reshape(6)
        self._row = np.zeros(3)

    @property
    def inv(self) -> np.ndarray:
        """(J J^T + lambda^2 I)^-1 (3, 3) of the last update (a new array)."""
        i00, i01, i02, i11, i12, i22 = self._inv
        return np.array([[i00, i01, i02], [i01, i11, i12], [i02, i12, i22]])

    def update(self, jac_p: np.ndarray) -> None:
        """Factor (J J^T + lambda^2 I)^-1 for this tick's Jacobian ``jac_p`` (3, n), m/rad.

        ``jac_p`` is referenced, not copied: do not change it before the tick's :meth:`apply` calls.

        ``sigma_min`` is exact whenever damping is active; when a cheap bound already proves
        sigma_min >= eps (no damping) it holds that lower bound instead.
        """
        self._jac = jac_p  # kept by reference for apply(): the caller's array for this tick
        np.dot(jac_p, jac_p.T, out=self.jjt)
        (m00, m01, m02), (_, m11, m12), (_, _, m22) = self.jjt.tolist()
        self.sigma_min, self.damping_sq, *inv = damped_inverse_sym3(m00, m01, m02, m11, m12, m22,
                                                                    self.sigma_eps, self.lambda_max)
        self._inv = tuple(inv)

    def _solve(self, v0: float, v1: float, v2: float, k: float) -> tuple[float, float, float]:
        i00, i01, i02, i11, i12, i22 = self._inv
        return ((i00 * v0 + i01 * v1 + i02 * v2) * k, (i01 * v0 + i11 * v1 + i12 * v2) * k,
                (i02 * v0 + i12 * v1 + i22 * v2) * k)

    def apply(self, vec3, out: np.ndarray) -> np.ndarray:
        """``out`` (n,) = J^+ ``vec3`` with the factors of the last :meth:`update`."""
        self._row[:] = self._solve(float(vec3[0]), float(vec3[1]), float(vec3[2]), 1.0)
        np.dot(self._row, self._jac, out=out)  # (J^T y)^T
        return out

    def apply_pair(self, xp, xv, scale: float, out: np.ndarray) -> np.ndarray:
        """``out`` (2, n) = scale * [J^+ xp, J^+ xv] for float 3-sequences ``xp``, ``xv`` (one numpy product)."""
        i00, i01, i02, i11, i12, i22 = self._inv
        a0, a1, a2 = xp[0] * scale, xp[1] * scale, xp[2] * scale
        b0, b1, b2 = xv[0] * scale, xv[1] * scale, xv[2] * scale
        r = self._rows_flat
        r[0] = i00 * a0 + i01 * a1 + i02 * a2
        r[1] = i01 * a0 + i11 * a1 + i12 * a2
        r[2] = i02 * a0 + i12 * a1 + i22 * a2
        r[3] = i00 * b0 + i01 * b1 + i02 * b2
        r[4] = i01 * b0 + i11 * b1 + i12 * b2
        r[5] = i02 * b0 + i12 * b1 + i22 * b2
        np.dot(self._rows, self._jac, out=out)
        return out

    def matrix(self) -> np.ndarray:
        """The full J^+ (n, 3) (allocates; for tests and diagnostics)."""
        return self._jac.T @ self.inv
