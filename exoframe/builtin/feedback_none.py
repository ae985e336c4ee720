"""C0 of the paper's ablation: no force feedback (tau_ff = 0, q_d = q_d0)."""

from __future__ import annotations

from exoframe.kinds.base import PluginConfig
from exoframe.kinds.feedback import FeedbackInput, FeedbackOutput, FeedbackStrategy


class NoFeedback(FeedbackStrategy):
    """Position impedance with gravity compensation only: the operator feels nothing of the contact."""

    reflects_force = False  # no force path: the passivity layer's slave port carries no power

    class Config(PluginConfig):
        """No parameters."""

    def compute(self, inp: FeedbackInput, out: FeedbackOutput) -> None:
        """C0: q_d = q_d0, no feed-forward torque."""
        out.q_d_rad[:] = inp.q_d0_rad
        out.dq_d_rad_s[:] = inp.dq_d0_rad_s
        out.tau_ff_nm.fill(0.0)
        out.alpha = 1.0
