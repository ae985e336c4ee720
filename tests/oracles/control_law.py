"""Test oracle of the master control law (eq. 10-15): the component classes, stepped one by one in Python.

The normative implementation is the compiled tick :func:`exoframe._kernels.compliance_offset.compliance_tick`
(what :class:`exoframe.control.compliance_offset.ComplianceOffset` runs). These classes compute the same
equations another way -- per equation, on Python floats and numpy -- so a test can step them side by side
with the kernel (``tests/unit/test_feedback_fused.py``) and check each equation on its own against
independent maths (``tests/unit/test_control_law.py``). Nothing in the library imports this module.
"""

from __future__ import annotations

import math

import numpy as np

from exoframe.control.blending import high_force
from exoframe.control.pseudo_inverse import damped_inverse_sym3
from exoframe.control.virtual_compliance import bound_offset, continuous_matrices, discretise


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
                            float(self.ad[i + 3, i + 3]), float(self.bd[i, i]), float(self.bd[i + 3, i]))
                           for i in range(3))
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


class ForceTriggeredAlpha:
    """Eq. (14) with an optional hysteresis band (N); ``high_force`` is the latched state."""

    __slots__ = ("f_safe_n", "alpha_low", "alpha_high", "hysteresis_n", "high_force", "switches")

    def __init__(self, f_safe_n: float, alpha_low: float = 0.85, alpha_high: float = 0.25,
                 hysteresis_n: float = 0.0) -> None:
        if not f_safe_n > 0:
            raise ValueError(f"f_safe_n must be > 0 N, got {f_safe_n}")
        if not 0.0 <= hysteresis_n < f_safe_n:
            raise ValueError(f"hysteresis_n must be in [0, f_safe_n={f_safe_n}) N, got {hysteresis_n}")
        self.f_safe_n = float(f_safe_n)
        self.alpha_low = float(alpha_low)
        self.alpha_high = float(alpha_high)
        self.hysteresis_n = float(hysteresis_n)
        self.high_force = False
        #: number of alpha changes since reset (how much it chattered)
        self.switches = 0

    def reset(self) -> None:
        """Back to the low-force state."""
        self.high_force = False
        self.switches = 0

    def update(self, f_ref_n) -> float:
        """The weight alpha for this tick's force reference ``f_ref_n`` (3,), N (array or 3 floats)."""
        f0, f1, f2 = f_ref_n.tolist() if isinstance(f_ref_n, np.ndarray) else f_ref_n
        f = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
        high = high_force(f, self.high_force, self.f_safe_n, self.hysteresis_n)
        if high != self.high_force:
            self.switches += 1
            self.high_force = high
        return self.alpha_high if high else self.alpha_low


def blend_reference(alpha: float, q_d0: np.ndarray, dq_ff: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Eq. (15) into ``out``: alpha q_d0 + (1 - alpha)(q_d0 + dq_ff) = q_d0 + (1 - alpha) dq_ff."""
    np.multiply(dq_ff, 1.0 - alpha, out=out)
    out += q_d0
    return out
