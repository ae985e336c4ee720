"""C3 of the paper's ablation, the full scheme: force-triggered blending (eq. 14-15) plus tau_ff.

    alpha = 0.85 if |F_ref| < F_safe else 0.25                (14)  (optional hysteresis band)
    q_d   = alpha q_d0 + (1 - alpha)(q_d0 + dq_ff)            (15)
    tau_ff = J_p,h^T F_ref                                     (16)
"""

from __future__ import annotations

from exoframe.builtin.feedback_compliance import CompliantStrategyConfig
from exoframe.control.compliance_offset import ComplianceOffset
from exoframe.kinds.feedback import FeedbackContext, FeedbackInput, FeedbackOutput, FeedbackStrategy
from exoframe.profile import resolve_control_config


class ForceBlend(FeedbackStrategy):
    """Tracks the operator at low force, yields to the compliant reference at high force.

    ``offset.high_force`` / ``offset.switches`` hold the eq. (14) switch's state
    (:func:`~exoframe.control.blending.high_force`, run inside the compiled tick)."""

    Config = CompliantStrategyConfig

    def __init__(self, config, context: FeedbackContext) -> None:
        super().__init__(config, context)
        self.control = resolve_control_config(context.profile, config.control)  # validates the switch too
        self.offset = ComplianceOffset(self.control, context.dt_s)

    def reset(self) -> None:
        """Forget the compliance filter's state (engage, re-clutch)."""
        self.offset.reset()

    def compute(self, inp: FeedbackInput, out: FeedbackOutput) -> None:
        """C3: q_d blended by the force-triggered alpha (eq. 14-15) and tau_ff = J^T F_ref (eq. 16)."""
        if not inp.feedback_ok:  # stale reports: add nothing and forget the filter state
            self.offset.reset()
            out.alpha = 1.0
            out.q_d_rad[:] = inp.q_d0_rad
            out.dq_d_rad_s[:] = inp.dq_d0_rad_s
            out.tau_ff_nm.fill(0.0)
            return
        # eq. (14)-(16): alpha, q_d = q_d0 + (1 - alpha) dq_ff, tau_ff = J^T F_ref, in one compiled pass
        self.offset.tick(inp, out, True, self.config.include_force_reflection)
