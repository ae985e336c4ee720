"""C3 of the paper's ablation, the full scheme: force-triggered blending (eq. 14-15) plus tau_ff.

    alpha = 0.85 if |F_ref| < F_safe else 0.25                (14)  (optional hysteresis band)
    q_d   = alpha q_d0 + (1 - alpha)(q_d0 + dq_ff)            (15)
    tau_ff = J_p,h^T F_ref                                     (16)
"""

from __future__ import annotations

from exoframe.builtin.feedback_compliance import CompliantStrategyConfig
import numpy as np

from exoframe.control.blending import ForceTriggeredAlpha
from exoframe.control.compliance_offset import ComplianceOffset, force_reflection_torque
from exoframe.control.config import resolve_control_config
from exoframe.kinds.feedback import FeedbackContext, FeedbackInput, FeedbackOutput, FeedbackStrategy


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
        a = self.alpha.update(f)
        out.alpha = a
        off = self.offset
        off.update(inp, 1.0 - a, f)  # eq. (15): q_d = q_d0 + (1 - alpha) dq_ff
        np.add(inp.q_d0_rad, off.dq_ff_rad, out=out.q_d_rad)
        np.add(inp.dq_d0_rad_s, off.ddq_ff_rad_s, out=out.dq_d_rad_s)
        if self.config.include_force_reflection:
            force_reflection_torque(inp.jac_p, inp.f_ref_n, out.tau_ff_nm)
        else:
            out.tau_ff_nm.fill(0.0)
