"""The compliant joint offset dq_ff of eq. (10)-(13), shared by the C2 and C3 strategies.

Per tick: e_F = F_ref - F_des (10, 11) -> virtual compliance dp_ff (12) -> dq_ff = J_p,h^+ dp_ff (13), and
its rate J_p,h^+ d(dp_ff)/dt (the J-dot term is neglected: it is second order in the small offset).
"""

from __future__ import annotations

import numpy as np

from exoframe.control.config import ControlConfig
from exoframe.control.desired_force import DesiredForce
from exoframe.control.pseudo_inverse import DampedPseudoInverse
from exoframe.control.virtual_compliance import VirtualCompliance
from exoframe.kinds.feedback import FeedbackInput

_ZERO3 = (0.0, 0.0, 0.0)


class ComplianceOffset:
    """Eq. (10)-(13) without array allocation. After :meth:`update`, ``joint_pair`` (2, n) holds
    scale * [dq_ff (rad), d(dq_ff)/dt (rad/s)] (``dq_ff_rad`` / ``ddq_ff_rad_s`` are views of its rows)."""

    def __init__(self, cfg: ControlConfig, dt_s: float, n: int = 7) -> None:
        self.cfg = cfg
        self.desired_force = DesiredForce(cfg.array("k_f_n_per_m"), cfg.array("c_f_n_s_per_m"))
        self.compliance = VirtualCompliance(cfg.array("m_a_kg"), cfg.array("c_a_n_s_per_m"),
                                            cfg.array("k_a_n_per_m"), dt_s, cfg.delta_p_max_m,
                                            cfg.discretisation)
        self.pinv = DampedPseudoInverse(n, cfg.pinv_sigma_eps, cfg.pinv_lambda_max)
        self.latch_origin = cfg.desired_force_origin == "engage"
        self.p_0 = [0.0, 0.0, 0.0]
        #: last force error e_F (eq. 11), N
        self.e_f = _ZERO3
        self.joint_pair = np.zeros((2, n))
        self.dq_ff_rad = self.joint_pair[0]
        self.ddq_ff_rad_s = self.joint_pair[1]
        self._latched = False

    def reset(self) -> None:
        """Zero the filter and forget the latched p_0 (it is re-latched on the next update)."""
        self.compliance.reset()
        self.joint_pair.fill(0.0)
        self._latched = False

    def update(self, inp: FeedbackInput, scale: float = 1.0, f_ref=None) -> None:
        """One tick of eq. (10)-(13) from ``inp``; the joint offsets are multiplied by ``scale``.

        ``f_ref``: F_ref as three floats when the caller already has them (else read from ``inp``)."""
        p = inp.p_act_m.tolist()
        if self.latch_origin:
            if not self._latched:
                self.p_0[:] = p
                self._latched = True
            p_0, dp_0 = self.p_0, _ZERO3
        else:
            p_0, dp_0 = inp.p_0_m.tolist(), inp.dp_0_m_s.tolist()
        self.e_f = e = self.desired_force.error3(f_ref if f_ref is not None else inp.f_ref_n.tolist(), p, inp.dp_act_m_s.tolist(), p_0, dp_0)
        vc = self.compliance
        vc.step3(e[0], e[1], e[2])
        x = vc.x
        self.pinv.update(inp.jac_p)
        self.pinv.apply_pair(x[:3], x[3:], scale, self.joint_pair)


def force_reflection_torque(jac_p: np.ndarray, f_ref_n: np.ndarray, out: np.ndarray) -> np.ndarray:
    """tau_ff = J_p,h(q_h)^T F_ref (the force-rendering torque of eq. 16), N m, into ``out`` (n,)."""
    np.dot(f_ref_n, jac_p, out=out)
    return out
