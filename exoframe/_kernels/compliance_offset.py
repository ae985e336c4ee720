"""The compiled (numba) C2/C3 tick that :mod:`exoframe.control.compliance_offset` runs: eq. (10)-(16).

This is the normative implementation of the control law (it is what runs); the Python component classes
of ``tests/oracles/control_law.py`` are a test oracle stepped side by side with it.

In order: e_F = F_ref - K_f (p_act - p_0) - C_f (dp_act - dp_0) (10, 11); the virtual compliance step
x' = G [x; e_F] with G = [Ad | Bd] (12) and the bound on |dp_ff| with anti-windup; for C3 the
force-triggered weight alpha (14, with the optional hysteresis band) and scale = 1 - alpha (15), else the
caller's scale; (J J^T + lambda^2 I)^-1 with the closed-form singular-region damping of
:mod:`exoframe.control.pseudo_inverse`; and the product [F_ref | 0; scale y_p; scale y_v] J giving
tau_ff = J^T F_ref (16), dq_ff and its rate (13), added to q_d0 / dq_d0.

Layouts (float64; the index constants below are compile-time constants inside the kernel):

* ``coef`` (10, 9), read only: rows ``COEF_G`` (0-5) = G = [Ad | Bd]; rows ``COEF_KC`` (6-8), columns 0-5
  = [K_f | C_f]; row ``COEF_PAR`` (9), columns ``PAR_*`` = delta_p_max (m), sigma_eps (m/rad),
  lambda_max (m/rad), F_safe (N), hysteresis (N), alpha_low, alpha_high.
* ``st`` (``ST_SIZE``,), read and written: ``ST_X`` .. +5 the filter state x = [dp_ff (m), d(dp_ff)/dt (m/s)],
  ``ST_HIGH`` the eq. (14) switch, ``ST_SWITCHES`` its count; written each tick: ``ST_E_F`` .. +2 the force
  error (N), ``ST_SIGMA_MIN`` (m/rad), ``ST_DAMPING_SQ`` ((m/rad)^2), ``ST_CLIPPED``, ``ST_ALPHA``.
* ``cart``: the Cartesian inputs (F_ref (N), p_act (m), dp_act (m/s), p_0 (m), dp_0 (m/s)), each (3,).
* ``joint``: (q_d0 (rad), dq_d0 (rad/s)) read, (q_d (rad), dq_d (rad/s), tau_ff (N m)) written, each (n,).
* ``prod`` (3, n), written: [tau_ff, dq_ff, ddq_ff].
"""

from __future__ import annotations

import math

import numba as nb

from exoframe._kernels.common import F1, F2
from exoframe.control.blending import high_force
from exoframe.control.desired_force import force_error3
from exoframe.control.pseudo_inverse import damped_inverse_sym3
from exoframe.control.virtual_compliance import bound_offset

# rows of ``coef``
COEF_G = 0  # G = [Ad | Bd], 6 rows
COEF_KC = 6  # [K_f | C_f], 3 rows
COEF_PAR = 9  # the scalar parameters, columns PAR_*
COEF_SHAPE = (10, 9)
# columns of the parameter row
PAR_DELTA_P_MAX = 0
PAR_SIGMA_EPS = 1
PAR_LAMBDA_MAX = 2
PAR_F_SAFE = 3
PAR_HYSTERESIS = 4
PAR_ALPHA_LOW = 5
PAR_ALPHA_HIGH = 6
# entries of ``st``
ST_X = 0  # dp_ff (0-2), d(dp_ff)/dt (3-5)
ST_HIGH = 6
ST_SWITCHES = 7
ST_E_F = 8  # 8-10
ST_SIGMA_MIN = 11
ST_DAMPING_SQ = 12
ST_CLIPPED = 13
ST_ALPHA = 14
ST_SIZE = 15

_CART = nb.types.UniTuple(F1, 5)
_JOINT = nb.types.UniTuple(F1, 5)
_SIG = nb.void(_CART, F2, F2, F1, nb.float64, nb.boolean, nb.boolean, _JOINT, F2)


@nb.njit(cache=True, nogil=True, inline="always")
def _row(g, r, x0, x1, x2, x3, x4, x5, e0, e1, e2):
    return (g[r, 0] * x0 + g[r, 1] * x1 + g[r, 2] * x2 + g[r, 3] * x3 + g[r, 4] * x4 + g[r, 5] * x5
            + g[r, 6] * e0 + g[r, 7] * e1 + g[r, 8] * e2)


@nb.njit(_SIG, cache=True, nogil=True, boundscheck=False)
def compliance_tick(cart, jac, coef, st, scale, blend, tau, joint, prod):
    """One tick (see the module docstring). ``blend``: C3 (alpha from |F_ref|, scale = 1 - alpha);
    ``tau``: fill tau_ff = J^T F_ref (else zero). Writes q_d = q_d0 + dq_ff and dq_d = dq_d0 + ddq_ff."""
    f_ref, p_act, dp_act, p_0, dp_0 = cart
    q_d0, dq_d0, q_d, dq_d, tau_ff = joint
    n = jac.shape[1]
    # eq. (10)-(11)
    e0, e1, e2 = force_error3(coef, COEF_KC, f_ref, p_act, dp_act, p_0, dp_0)
    st[ST_E_F], st[ST_E_F + 1], st[ST_E_F + 2] = e0, e1, e2
    # eq. (12): x' = Ad x + Bd e_F
    x0, x1, x2 = st[ST_X], st[ST_X + 1], st[ST_X + 2]
    x3, x4, x5 = st[ST_X + 3], st[ST_X + 4], st[ST_X + 5]
    p0 = _row(coef, COEF_G, x0, x1, x2, x3, x4, x5, e0, e1, e2)
    p1 = _row(coef, COEF_G + 1, x0, x1, x2, x3, x4, x5, e0, e1, e2)
    p2 = _row(coef, COEF_G + 2, x0, x1, x2, x3, x4, x5, e0, e1, e2)
    v0 = _row(coef, COEF_G + 3, x0, x1, x2, x3, x4, x5, e0, e1, e2)
    v1 = _row(coef, COEF_G + 4, x0, x1, x2, x3, x4, x5, e0, e1, e2)
    v2 = _row(coef, COEF_G + 5, x0, x1, x2, x3, x4, x5, e0, e1, e2)
    p0, p1, p2, v0, v1, v2, clipped = bound_offset(p0, p1, p2, v0, v1, v2, coef[COEF_PAR, PAR_DELTA_P_MAX])
    st[ST_X], st[ST_X + 1], st[ST_X + 2] = p0, p1, p2
    st[ST_X + 3], st[ST_X + 4], st[ST_X + 5] = v0, v1, v2
    st[ST_CLIPPED] = 1.0 if clipped else 0.0
    # eq. (14)-(15)
    if blend:
        fn = math.sqrt(f_ref[0] * f_ref[0] + f_ref[1] * f_ref[1] + f_ref[2] * f_ref[2])
        was = st[ST_HIGH] != 0.0
        high = high_force(fn, was, coef[COEF_PAR, PAR_F_SAFE], coef[COEF_PAR, PAR_HYSTERESIS])
        if high != was:
            st[ST_SWITCHES] += 1.0
            st[ST_HIGH] = 1.0 if high else 0.0
        alpha = coef[COEF_PAR, PAR_ALPHA_HIGH] if high else coef[COEF_PAR, PAR_ALPHA_LOW]
        st[ST_ALPHA] = alpha
        scale = 1.0 - alpha
    # eq. (13): (J J^T + lambda^2 I)^-1, upper triangle
    m00 = m01 = m02 = m11 = m12 = m22 = 0.0
    for i in range(n):
        j0, j1, j2 = jac[0, i], jac[1, i], jac[2, i]
        m00 += j0 * j0
        m01 += j0 * j1
        m02 += j0 * j2
        m11 += j1 * j1
        m12 += j1 * j2
        m22 += j2 * j2
    sigma, d, i00, i01, i02, i11, i12, i22 = damped_inverse_sym3(
        m00, m01, m02, m11, m12, m22, coef[COEF_PAR, PAR_SIGMA_EPS], coef[COEF_PAR, PAR_LAMBDA_MAX])
    st[ST_SIGMA_MIN] = sigma
    st[ST_DAMPING_SQ] = d
    # rows [F_ref, scale y_p, scale y_v], then one product with J
    a0, a1, a2 = p0 * scale, p1 * scale, p2 * scale
    b0, b1, b2 = v0 * scale, v1 * scale, v2 * scale
    yp0, yp1, yp2 = i00 * a0 + i01 * a1 + i02 * a2, i01 * a0 + i11 * a1 + i12 * a2, i02 * a0 + i12 * a1 + i22 * a2
    yv0, yv1, yv2 = i00 * b0 + i01 * b1 + i02 * b2, i01 * b0 + i11 * b1 + i12 * b2, i02 * b0 + i12 * b1 + i22 * b2
    f0, f1, f2 = (f_ref[0], f_ref[1], f_ref[2]) if tau else (0.0, 0.0, 0.0)
    for i in range(n):
        j0, j1, j2 = jac[0, i], jac[1, i], jac[2, i]
        t = f0 * j0 + f1 * j1 + f2 * j2
        dq = yp0 * j0 + yp1 * j1 + yp2 * j2
        ddq = yv0 * j0 + yv1 * j1 + yv2 * j2
        prod[0, i] = t
        prod[1, i] = dq
        prod[2, i] = ddq
        tau_ff[i] = t
        q_d[i] = q_d0[i] + dq
        dq_d[i] = dq_d0[i] + ddq
