"""One compiled pass (numba) for a C2/C3 tick: eq. (10)-(16) from the strategy's inputs to its outputs.

In order: e_F = F_ref - K_f (p_act - p_0) - C_f (dp_act - dp_0) (10, 11); the virtual compliance step
x' = G [x; e_F] with G = [Ad | Bd] (12) and the bound on |dp_ff| with anti-windup; for C3 the
force-triggered weight alpha (14, with the optional hysteresis band) and scale = 1 - alpha (15), else the
caller's scale; (J J^T + lambda^2 I)^-1 with the closed-form singular-region damping of
:mod:`exoframe.control.pseudo_inverse`; and the product [F_ref | 0; scale y_p; scale y_v] J giving
tau_ff = J^T F_ref (16), dq_ff and its rate (13), added to q_d0 / dq_d0.

The component classes (:class:`~exoframe.control.desired_force.DesiredForce`,
:class:`~exoframe.control.virtual_compliance.VirtualCompliance`,
:class:`~exoframe.control.pseudo_inverse.DampedPseudoInverse`, :class:`~exoframe.control.blending.ForceTriggeredAlpha`)
stay the reference implementation: a test steps them side by side with this pass.

Layouts (float64): ``kc`` (3, 6) = [K_f | C_f]; ``g`` (6, 9) = [Ad | Bd]; ``par`` (7,) = [delta_p_max (m),
sigma_eps (m/rad), lambda_max (m/rad), F_safe (N), hysteresis (N), alpha_low, alpha_high]; ``st`` (15,),
read and written: x = [dp_ff, d(dp_ff)/dt] (0-5), high_force (6), switches (7), and the tick's e_F (8-10),
sigma_min (11), lambda^2 (12), clipped (13), alpha (14); ``prod`` (3, n), written: [tau_ff, dq_ff, ddq_ff].
"""

from __future__ import annotations

import math

import numba as nb

from exoframe._kernels.common import F1, F2
from exoframe.control.blending import high_force
from exoframe.control.pseudo_inverse import damped_inverse_sym3
from exoframe.control.virtual_compliance import bound_offset

_SIG = nb.void(F1, F1, F1, F1, F1, F2, F2, F2, F1, F1, nb.float64, nb.boolean, nb.boolean,
               F1, F1, F1, F1, F1, F2)


@nb.njit(cache=True, nogil=True, inline="always")
def _row(g, r, x0, x1, x2, x3, x4, x5, e0, e1, e2):
    return (g[r, 0] * x0 + g[r, 1] * x1 + g[r, 2] * x2 + g[r, 3] * x3 + g[r, 4] * x4 + g[r, 5] * x5
            + g[r, 6] * e0 + g[r, 7] * e1 + g[r, 8] * e2)


@nb.njit(_SIG, cache=True, nogil=True, boundscheck=False)
def compliance_tick(f_ref, p_act, dp_act, p_0, dp_0, jac, kc, g, par, st, scale, blend, tau,
                    q_d0, dq_d0, q_d, dq_d, tau_ff, prod):
    """One tick (see the module docstring). ``blend``: C3 (alpha from |F_ref|, scale = 1 - alpha);
    ``tau``: fill tau_ff = J^T F_ref (else zero). Writes q_d = q_d0 + dq_ff and dq_d = dq_d0 + ddq_ff."""
    n = jac.shape[1]
    # eq. (10)-(11)
    d0, d1, d2 = p_act[0] - p_0[0], p_act[1] - p_0[1], p_act[2] - p_0[2]
    w0, w1, w2 = dp_act[0] - dp_0[0], dp_act[1] - dp_0[1], dp_act[2] - dp_0[2]
    e = (f_ref[0] - (kc[0, 0] * d0 + kc[0, 1] * d1 + kc[0, 2] * d2) - (kc[0, 3] * w0 + kc[0, 4] * w1 + kc[0, 5] * w2),
         f_ref[1] - (kc[1, 0] * d0 + kc[1, 1] * d1 + kc[1, 2] * d2) - (kc[1, 3] * w0 + kc[1, 4] * w1 + kc[1, 5] * w2),
         f_ref[2] - (kc[2, 0] * d0 + kc[2, 1] * d1 + kc[2, 2] * d2) - (kc[2, 3] * w0 + kc[2, 4] * w1 + kc[2, 5] * w2))
    st[8], st[9], st[10] = e
    # eq. (12): x' = Ad x + Bd e_F
    x0, x1, x2, x3, x4, x5 = st[0], st[1], st[2], st[3], st[4], st[5]
    e0, e1, e2 = e
    p0 = _row(g, 0, x0, x1, x2, x3, x4, x5, e0, e1, e2)
    p1 = _row(g, 1, x0, x1, x2, x3, x4, x5, e0, e1, e2)
    p2 = _row(g, 2, x0, x1, x2, x3, x4, x5, e0, e1, e2)
    v0 = _row(g, 3, x0, x1, x2, x3, x4, x5, e0, e1, e2)
    v1 = _row(g, 4, x0, x1, x2, x3, x4, x5, e0, e1, e2)
    v2 = _row(g, 5, x0, x1, x2, x3, x4, x5, e0, e1, e2)
    p0, p1, p2, v0, v1, v2, clipped = bound_offset(p0, p1, p2, v0, v1, v2, par[0])
    st[0], st[1], st[2], st[3], st[4], st[5] = p0, p1, p2, v0, v1, v2
    st[13] = 1.0 if clipped else 0.0
    # eq. (14)-(15)
    if blend:
        fn = math.sqrt(f_ref[0] * f_ref[0] + f_ref[1] * f_ref[1] + f_ref[2] * f_ref[2])
        was = st[6] != 0.0
        high = high_force(fn, was, par[3], par[4])
        if high != was:
            st[7] += 1.0
            st[6] = 1.0 if high else 0.0
        alpha = par[6] if high else par[5]
        st[14] = alpha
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
    sigma, d, i00, i01, i02, i11, i12, i22 = damped_inverse_sym3(m00, m01, m02, m11, m12, m22, par[1], par[2])
    st[11] = sigma
    st[12] = d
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
