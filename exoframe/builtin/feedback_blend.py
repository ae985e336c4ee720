"""C3 of the paper's ablation, the full scheme: force-triggered blending (eq. 14-15) plus tau_ff.

    alpha = 0.85 if |F_ref| < F_safe else 0.25                (14)  (optional hysteresis band)
    q_d   = alpha q_d0 + (1 - alpha)(q_d0 + dq_ff)            (15)
    tau_ff = J_p,h^T F_ref                                     (16)
"""

from __future__ import annotations

import math

import numpy as np

from exoframe.builtin.feedback_compliance import CompliantStrategyConfig
from exoframe.control.blending import ForceTriggeredAlpha
from exoframe.control.compliance_offset import ComplianceOffset
from exoframe.control.config import resolve_control_config
from exoframe.kinds.feedback import FeedbackContext, FeedbackInput, FeedbackOutput, FeedbackStrategy

_add = np.add


class ForceBlend(FeedbackStrategy):
    """Tracks the operator at low force, yields to the compliant reference at high force."""

    Config = CompliantStrategyConfig

    def __init__(self, config, context: FeedbackContext) -> None:
        super().__init__(config, context)
        self.control = c = resolve_control_config(context.profile, config.control)
        self.offset = ComplianceOffset(c, context.dt_s)
        self.alpha = ForceTriggeredAlpha(c.f_safe_n, c.alpha_low, c.alpha_high, c.hysteresis_n)

    def reset(self) -> None:
        self.offset.reset()
        self.alpha.reset()

    def compute(self, inp: FeedbackInput, out: FeedbackOutput) -> None:
        if not inp.feedback_ok:  # stale reports: add nothing and forget the filter state
            self.offset.reset()
            self.alpha.reset()
            out.alpha = 1.0
            out.q_d_rad[:] = inp.q_d0_rad
            out.dq_d_rad_s[:] = inp.dq_d0_rad_s
            out.tau_ff_nm.fill(0.0)
            return
        f = inp.f_ref_n.tolist()
        # eq. (14) (ForceTriggeredAlpha.update, inlined on the same state)
        al = self.alpha
        f0, f1, f2 = f
        fn = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
        if al.high_force:
            high = not fn < al.f_safe_n - al.hysteresis_n
        else:
            high = fn >= al.f_safe_n
        if high != al.high_force:
            al.switches += 1
            al.high_force = high
        out.alpha = a = al.alpha_high if high else al.alpha_low
        off = self.offset
        tau = self.config.include_force_reflection
        off.update(inp, 1.0 - a, f, tau)  # eq. (15): q_d = q_d0 + (1 - alpha) dq_ff; tau_ff in the same product
        _add(inp.q_d0_rad, off.dq_ff_rad, out.q_d_rad)
        _add(inp.dq_d0_rad_s, off.ddq_ff_rad_s, out.dq_d_rad_s)
        if tau:
            out.tau_ff_nm[:] = off.tau_ff_nm  # J_p,h^T F_ref
        else:
            out.tau_ff_nm.fill(0.0)
