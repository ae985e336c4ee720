"""C1 of the paper's ablation: direct force reflection, tau_ff = J_p,h(q_h)^T F_ref, q_d = q_d0."""

from __future__ import annotations

from exoframe.control.compliance_offset import force_reflection_torque
from exoframe.kinds.base import PluginConfig
from exoframe.kinds.feedback import FeedbackInput, FeedbackOutput, FeedbackStrategy


class ForceReflection(FeedbackStrategy):
    """Renders the scaled slave contact force as a joint torque; the reference is the operator's own."""

    class Config(PluginConfig):
        """No parameters: F_ref already carries lambda_f (profile ``teleop.lambda_f``, eq. 7)."""

    def compute(self, inp: FeedbackInput, out: FeedbackOutput) -> None:
        """C1: q_d = q_d0 and tau_ff = J_p^T F_ref (pure force reflection)."""
        out.q_d_rad[:] = inp.q_d0_rad
        out.dq_d_rad_s[:] = inp.dq_d0_rad_s
        out.alpha = 1.0
        if inp.feedback_ok:
            force_reflection_torque(inp.jac_p, inp.f_ref_n, out.tau_ff_nm)
        else:
            out.tau_ff_nm.fill(0.0)
