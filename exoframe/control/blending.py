"""Force-triggered blending of the operator's reference and the compliant one: eq. (14) and (15).

    alpha = alpha_low  (0.85)   if |F_ref| <  F_safe
            alpha_high (0.25)   if |F_ref| >= F_safe                          (14)
    q_d   = alpha q_d0 + (1 - alpha)(q_d0 + dq_ff) = q_d0 + (1 - alpha) dq_ff  (15)

With ``hysteresis_n`` = 0 (default) the switch is exactly eq. (14). With a band h > 0 the weight drops to
alpha_high when |F_ref| >= F_safe as before but returns to alpha_low only once |F_ref| < F_safe - h, so a
force hovering at the threshold does not make alpha (and q_d) chatter.

The switch is :func:`high_force`; it and eq. (15) run inside the compiled C2/C3 tick
(:mod:`exoframe._kernels.compliance_offset`).
"""

from __future__ import annotations

from numba.extending import register_jitable


@register_jitable  # plain Python here; callable from compiled code too
def high_force(f_norm_n: float, was_high: bool, f_safe_n: float, hysteresis_n: float) -> bool:
    """The eq. (14) switch's next state for |F_ref| = ``f_norm_n`` (N): high at or above F_safe; once high,
    low again only below F_safe - hysteresis."""
    return (not f_norm_n < f_safe_n - hysteresis_n) if was_high else f_norm_n >= f_safe_n
