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

Here: the set-up maths (A, B; Ad, Bd as G = [Ad | Bd]) and the bound; the per-tick step x' = G [x; e_F]
runs inside the compiled C2/C3 tick (:mod:`exoframe._kernels.compliance_offset`).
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


def discrete_matrices(m_a_kg, c_a_n_s_per_m, k_a_n_per_m, dt_s: float, method: str = "zoh") -> np.ndarray:
    """G = [Ad | Bd] (6, 9) of eq. (12) for 3x3 symmetric positive-definite M_a (kg), C_a (N s/m), K_a (N/m)
    at tick ``dt_s`` (s) by ``method``: x_{k+1} = G [x_k; e_F] (set-up time only)."""
    mats = [np.asarray(m, dtype=float).reshape(3, 3) for m in (m_a_kg, c_a_n_s_per_m, k_a_n_per_m)]
    ad, bd = discretise(*continuous_matrices(*mats), dt_s, method)
    return np.hstack([ad, bd])

