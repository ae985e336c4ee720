"""C2 of the paper's ablation: the virtual-compliance reference q_d = q_d0 + dq_ff (eq. 10-13).

Following the paper's cumulative ablation ("C2 further introduces a virtual compliance block" on top of
C1), the force-reflection torque tau_ff = J^T F_ref stays on; ``include_force_reflection = false`` gives
the compliance block alone.
"""

from __future__ import annotations

from typing import Any

from pydantic import Field, field_validator

from exoframe.control.compliance_offset import ComplianceOffset
from exoframe.control.config import ControlConfig
from exoframe.kinds.base import PluginConfig
from exoframe.kinds.feedback import FeedbackContext, FeedbackInput, FeedbackOutput, FeedbackStrategy
from exoframe.profile import resolve_control_config


class CompliantStrategyConfig(PluginConfig):
    """Shared by C2 and C3."""

    include_force_reflection: bool = Field(
        default=True, description="add tau_ff = J_p,h^T F_ref (N m) as in the paper's cumulative ablation")
    control: dict[str, Any] = Field(
        default_factory=dict, description="overrides of the profile's [control] table for this strategy "
                                          "only (fields of exoframe.control.config.ControlConfig)")

    @field_validator("control")
    @classmethod
    def _known_fields(cls, v: dict[str, Any]) -> dict[str, Any]:
        unknown = sorted(set(v) - set(ControlConfig.model_fields))
        if unknown:
            raise ValueError(f"unknown control field(s) {unknown}; allowed: {sorted(ControlConfig.model_fields)}")
        return v


class VirtualComplianceFeedback(FeedbackStrategy):
    """q_d = q_d0 + dq_ff, dq_d = dq_d0 + J^+ d(dp_ff)/dt, plus tau_ff unless switched off."""

    Config = CompliantStrategyConfig

    def __init__(self, config, context: FeedbackContext) -> None:
        super().__init__(config, context)
        self.control = resolve_control_config(context.profile, config.control)
        self.offset = ComplianceOffset(self.control, context.dt_s)

    def reset(self) -> None:
        """Forget the compliance filter's state (engage, re-clutch)."""
        self.offset.reset()

    def compute(self, inp: FeedbackInput, out: FeedbackOutput) -> None:
        """C2: q_d = q_d0 + the virtual compliance's offset (eq. 10-13, alpha = 0) and tau_ff = J^T F_ref."""
        out.alpha = 0.0
        if not inp.feedback_ok:  # stale reports: add nothing and forget the filter state
            self.offset.reset()
            out.q_d_rad[:] = inp.q_d0_rad
            out.dq_d_rad_s[:] = inp.dq_d0_rad_s
            out.tau_ff_nm.fill(0.0)
            return
        # dq_ff, its rate and (if asked) tau_ff = J^T F_ref, added to the reference in one compiled pass
        self.offset.tick(inp, out, False, self.config.include_force_reflection)
