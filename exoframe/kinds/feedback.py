"""Force-feedback strategy: how the slave's contact force shapes the master's reference and torque."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from exoframe.kinds.base import Plugin, check_tick_period

N = 7


class FeedbackInput:
    """Preallocated per-tick input to a strategy (master side).

    Attributes:
        q_h_rad, dq_h_rad_s: measured master joints (7,).
        q_d0_rad, dq_d0_rad_s: the operator's reference joints (7,) (eq. 8's q_d0).
        jac_p: master positional Jacobian J_p,h (3, 7), m/rad, in the exo base frame.
        p_act_m, dp_act_m_s: master end-effector position / velocity (3,), exo base frame.
        p_0_m, dp_0_m_s: the reference position / velocity p_{p,h,0} of eq. (10) (3,).
        f_ref_n: force reference F_ref = lambda_f F_ext,r (eq. 7), in the exo base frame (3,), N.
        feedback_ok: False when slave reports are stale (the strategy must then add nothing).
    """

    __slots__ = ("q_h_rad", "dq_h_rad_s", "q_d0_rad", "dq_d0_rad_s", "jac_p", "p_act_m", "dp_act_m_s",
                 "p_0_m", "dp_0_m_s", "f_ref_n", "feedback_ok")

    def __init__(self) -> None:
        self.q_h_rad = np.zeros(N)
        self.dq_h_rad_s = np.zeros(N)
        self.q_d0_rad = np.zeros(N)
        self.dq_d0_rad_s = np.zeros(N)
        self.jac_p = np.zeros((3, N))
        self.p_act_m = np.zeros(3)
        self.dp_act_m_s = np.zeros(3)
        self.p_0_m = np.zeros(3)
        self.dp_0_m_s = np.zeros(3)
        self.f_ref_n = np.zeros(3)
        self.feedback_ok = True


class FeedbackOutput:
    """Preallocated per-tick output: the desired joints q_d (eq. 15), their rate, and tau_ff (eq. 16).

    Attributes:
        q_d_rad, dq_d_rad_s: desired master joints and rates (7,).
        tau_ff_nm: feed-forward force-feedback torque (7,), N m.
        alpha: the blending weight of eq. (14) this tick (1.0 when the strategy does not blend).
    """

    __slots__ = ("q_d_rad", "dq_d_rad_s", "tau_ff_nm", "alpha")

    def __init__(self) -> None:
        self.q_d_rad = np.zeros(N)
        self.dq_d_rad_s = np.zeros(N)
        self.tau_ff_nm = np.zeros(N)
        self.alpha = 1.0


@dataclass
class FeedbackContext:
    """What a strategy is given: tick period (s) and the operator's profile (gains, lambda_f)."""

    dt_s: float
    profile: object = None
    extras: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_tick_period(self)


class FeedbackStrategy(Plugin, ABC):
    """A force-feedback strategy (C0–C3 of the paper's ablation, or a lab's own)."""

    def __init__(self, config, context: FeedbackContext) -> None:
        self.config = config
        self.context = context

    def reset(self) -> None:
        """Clear internal state (e.g. the virtual-compliance filter) at engage / re-clutch."""

    @abstractmethod
    def compute(self, inp: FeedbackInput, out: FeedbackOutput) -> None:
        """Fill ``out`` from ``inp``. Must not allocate."""
