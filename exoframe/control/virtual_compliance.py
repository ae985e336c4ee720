"""The virtual compliance of eq. (12), discretised so it is stable at any tick rate, with a bounded output.

    M_a d2(dp_ff) + C_a d(dp_ff) + K_a dp_ff = e_F        (12)

State x = [dp_ff, d(dp_ff)/dt] (6,), continuous dynamics dx = A x + B e_F with

    A = [[0, I], [-M_a^-1 K_a, -M_a^-1 C_a]],   B = [[0], [M_a^-1]].

For symmetric positive-definite M_a, C_a, K_a every eigenvalue of A has a negative real part (the energy
E = 1/2 v^T M_a v + 1/2 p^T K_a p has dE/dt = -v^T C_a v <= 0, and LaSalle rules out a non-zero invariant
set), so both discretisations offered are stable for every dt > 0:

- ``"zoh"`` (default): exact zero-order-hold discretisation, Ad = exp(A dt), Bd = int_0^dt exp(A s) ds B,
  both read off one matrix exponential of the augmented matrix [[A, B], [0, 0]] dt; |eig(Ad)| =
  exp(Re(lambda) dt) < 1. Exact for an input held over the tick.
- ``"backward-euler"``: implicit Euler, Ad = (I - dt A)^-1, Bd = Ad dt B; |eig| = 1/|1 - dt lambda| < 1.

The position part is then kept inside a ball of radius ``delta_p_max_m``; when it is clipped, the outward
velocity component is removed as well (anti-windup, so the filter does not keep pushing against the bound).

The per-tick step works on Python floats: with diagonal M_a, C_a, K_a the three axes are independent 2x2
systems (18 multiplications); otherwise one 6x9 numpy product.
"""

from __future__ import annotations

import math

import numpy as np
from numba.extending import register_jitable

from exoframe.control.matrix_exp import expm

METHODS = ("zoh", "backward-euler")


def continuous_matrices(m_a: np.ndarray, c_a: np.ndarray, k_a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A (6, 6), B (6, 3)) of eq. (12) in state-space form."""
    m_inv = np.linalg.inv(np.asarray(m_a, dtype=float).reshape(3, 3))
    a = np.zeros((6, 6))
    a[:3, 3:] = np.eye(3)
    a[3:, :3] = -m_inv @ np.asarray(k_a, dtype=float).reshape(3, 3)
    a[3:, 3:] = -m_inv @ np.asarray(c_a, dtype=float).reshape(3, 3)
    b = np.zeros((6, 3))
    b[3:, :] = m_inv
    return a, b


def discretise(a: np.ndarray, b: np.ndarray, dt_s: float, method: str = "zoh") -> tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd) of x_{k+1} = Ad x_k + Bd u_k for tick ``dt_s`` (s) by ``method`` (see module docstring)."""
    if not dt_s > 0:
        raise ValueError(f"dt_s must be > 0 s, got {dt_s}")
    n, m = b.shape
    if method == "zoh":
        aug = np.zeros((n + m, n + m))
        aug[:n, :n] = a * dt_s
        aug[:n, n:] = b * dt_s
        e = expm(aug)
        return e[:n, :n].copy(), e[:n, n:].copy()
    if method == "backward-euler":
        ad = np.linalg.inv(np.eye(n) - dt_s * a)
        return ad, ad @ (b * dt_s)
    raise ValueError(f"unknown discretisation {method!r}; allowed: {', '.join(METHODS)}")


@register_jitable  # plain Python here; callable from compiled code too
def bound_offset(p0: float, p1: float, p2: float, v0: float, v1: float, v2: float, lim: float) -> tuple:
    """Keep dp_ff inside the ball |dp_ff| <= ``lim`` (m); when clipped, drop the outward velocity too
    (anti-windup). Returns (p0, p1, p2, v0, v1, v2, clipped)."""
    norm = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
    clipped = norm > lim
    if clipped:
        k = lim / norm
        p0, p1, p2 = p0 * k, p1 * k, p2 * k
        outward = (v0 * p0 + v1 * p1 + v2 * p2) / lim  # along the unit normal p / lim
        if outward > 0.0:
            c = outward / lim
            v0 -= p0 * c
            v1 -= p1 * c
            v2 -= p2 * c
    return p0, p1, p2, v0, v1, v2, clipped


def _is_diagonal(m: np.ndarray) -> bool:
    return bool(np.all(m == np.diag(np.diag(m))))


class VirtualCompliance:
    """Eq. (12) stepped once per tick.

    Args:
        m_a_kg, c_a_n_s_per_m, k_a_n_per_m: 3x3 symmetric positive-definite M_a, C_a, K_a.
        dt_s: tick period, s.
        delta_p_max_m: bound on |dp_ff|, m.
        method: ``"zoh"`` or ``"backward-euler"``.

    ``x`` holds the state [dp_ff (m), d(dp_ff)/dt (m/s)] as six floats.
    """

    def __init__(self, m_a_kg, c_a_n_s_per_m, k_a_n_per_m, dt_s: float, delta_p_max_m: float,
                 method: str = "zoh") -> None:
        if not delta_p_max_m > 0:
            raise ValueError(f"delta_p_max_m must be > 0 m, got {delta_p_max_m}")
        mats = [np.asarray(m, dtype=float).reshape(3, 3) for m in (m_a_kg, c_a_n_s_per_m, k_a_n_per_m)]
        a, b = continuous_matrices(*mats)
        self.ad, self.bd = discretise(a, b, dt_s, method)
        self.delta_p_max_m = float(delta_p_max_m)
        self.decoupled = all(_is_diagonal(m) for m in mats)
        # per-axis 2x2 coefficients (pos row, vel row) for the decoupled case
        self._axes = tuple((float(self.ad[i, i]), float(self.ad[i, i + 3]), float(self.ad[i + 3, i]),
                            float(self.ad[i + 3, i + 3]), float(self.bd[i, i]), float(self.bd[i + 3, i])) for i in range(3))
        self._g = np.hstack([self.ad, self.bd])  # (6, 9) for the coupled case
        self._s = np.zeros(9)
        self._x_next = np.zeros(6)
        self.x = [0.0] * 6
        #: True when the last step hit the bound
        self.clipped = False

    def reset(self) -> None:
        """Zero the offset and its rate (engage, re-clutch, stale feedback)."""
        self.x[:] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self.clipped = False

    def spectral_radius(self) -> float:
        """Largest |eigenvalue| of Ad (< 1 means the unbounded filter is asymptotically stable)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.ad))))

    @property
    def delta_p_m(self) -> np.ndarray:
        """dp_ff (3,), m (a new array: for diagnostics and tests, not the tick)."""
        return np.array(self.x[:3])

    @property
    def delta_v_m_s(self) -> np.ndarray:
        """d(dp_ff)/dt (3,), m/s (a new array)."""
        return np.array(self.x[3:])

    def step(self, e_f_n) -> np.ndarray:
        """Advance one tick with force error ``e_f_n`` (3,), N; returns dp_ff (allocates: not the hot path)."""
        self.step3(float(e_f_n[0]), float(e_f_n[1]), float(e_f_n[2]))
        return self.delta_p_m

    def step3(self, e0: float, e1: float, e2: float) -> None:
        """Advance one tick with force error (e0, e1, e2), N, held over the tick (the hot path)."""
        x = self.x
        if self.decoupled:  # three independent 2x2 systems, unrolled
            (a11, a12, a21, a22, b1, b2), (c11, c12, c21, c22, d1, d2), (g11, g12, g21, g22, h1, h2) = self._axes
            p0, p1, p2, v0, v1, v2 = x
            x[0] = a11 * p0 + a12 * v0 + b1 * e0
            x[3] = a21 * p0 + a22 * v0 + b2 * e0
            x[1] = c11 * p1 + c12 * v1 + d1 * e1
            x[4] = c21 * p1 + c22 * v1 + d2 * e1
            x[2] = g11 * p2 + g12 * v2 + h1 * e2
            x[5] = g21 * p2 + g22 * v2 + h2 * e2
        else:
            s = self._s
            s[:6] = x
            s[6] = e0
            s[7] = e1
            s[8] = e2
            np.dot(self._g, s, out=self._x_next)
            x[:] = self._x_next.tolist()
        p0, p1, p2, v0, v1, v2, self.clipped = bound_offset(*x, self.delta_p_max_m)
        x[:] = (p0, p1, p2, v0, v1, v2)
