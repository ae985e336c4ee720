"""Force-feedback strategy: how the slave's contact force shapes the master's reference and torque."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from exoframe.kinds._arrays import array_field, owned_array
from exoframe.kinds.base import Plugin, check_tick_period

N = 7


class FeedbackInput:
    """Per-tick input to a strategy (master side), filled by the master station; the strategy only reads it.

    The arrays are the framework's, made at construction or handed in as float64 buffers of the field's
    shape (used as is, so they share memory with their owner), exposed as read-only properties (assigning
    raises :class:`AttributeError`). The master station builds its input over the master state and the exo
    model: ``q_h_rad`` and ``q_d0_rad`` are both the state's ``q_rad`` (eq. 8: q_d0 is what the master
    sensor measures), ``dq_h_rad_s`` and ``dq_d0_rad_s`` the state's ``dq_rad_s``, ``jac_p`` and ``p_act_m``
    the model's ``jac_p`` and ``ee_pos_m``; the other arrays are the record's own. ``feedback_ok`` is a plain
    attribute.

    Attributes:
        q_h_rad, dq_h_rad_s: measured master joints (7,), rad, rad/s.
        q_d0_rad, dq_d0_rad_s: the operator's reference joints (7,) (eq. 8's q_d0), rad, rad/s.
        jac_p: master positional Jacobian J_p,h (3, 7), m/rad, in the exo base frame.
        p_act_m, dp_act_m_s: master end-effector position / velocity (3,), exo base frame, m, m/s.
        p_0_m, dp_0_m_s: the reference position / velocity p_{p,h,0} of eq. (10) (3,), m, m/s.
        f_ref_n: force reference F_ref = lambda_f F_ext,r (eq. 7), in the exo base frame (3,), N.
        feedback_ok: False when slave reports are stale (the strategy must then add nothing).
    """

    __slots__ = ("_q_h_rad", "_dq_h_rad_s", "_q_d0_rad", "_dq_d0_rad_s", "_jac_p", "_p_act_m", "_dp_act_m_s",
                 "_p_0_m", "_dp_0_m_s", "_f_ref_n", "feedback_ok")

    q_h_rad = array_field("q_h_rad", "Measured master joint angles (7,), rad.", "inp")
    dq_h_rad_s = array_field("dq_h_rad_s", "Measured master joint velocities (7,), rad/s.", "inp")
    q_d0_rad = array_field("q_d0_rad", "The operator's reference joint angles q_d0 of eq. (8) (7,), rad.", "inp")
    dq_d0_rad_s = array_field("dq_d0_rad_s", "The reference joint velocities (7,), rad/s.", "inp")
    jac_p = array_field("jac_p", "Master positional Jacobian J_p,h (3, 7), m/rad, exo base frame.", "inp")
    p_act_m = array_field("p_act_m", "Master end-effector position (3,), m, exo base frame.", "inp")
    dp_act_m_s = array_field("dp_act_m_s", "Master end-effector velocity (3,), m/s, exo base frame.", "inp")
    p_0_m = array_field("p_0_m", "Reference position p_{p,h,0} of eq. (10) (3,), m.", "inp")
    dp_0_m_s = array_field("dp_0_m_s", "Reference velocity (3,), m/s.", "inp")
    f_ref_n = array_field("f_ref_n", "Force reference F_ref = lambda_f F_ext,r of eq. (7) (3,), N, exo base "
                                     "frame.", "inp")

    def __init__(self, *, q_h_rad: np.ndarray | None = None, dq_h_rad_s: np.ndarray | None = None,
                 q_d0_rad: np.ndarray | None = None, dq_d0_rad_s: np.ndarray | None = None,
                 jac_p: np.ndarray | None = None, p_act_m: np.ndarray | None = None,
                 dp_act_m_s: np.ndarray | None = None, p_0_m: np.ndarray | None = None,
                 dp_0_m_s: np.ndarray | None = None, f_ref_n: np.ndarray | None = None) -> None:
        self._q_h_rad = owned_array("FeedbackInput", "q_h_rad", q_h_rad, (N,), 0.0)
        self._dq_h_rad_s = owned_array("FeedbackInput", "dq_h_rad_s", dq_h_rad_s, (N,), 0.0)
        self._q_d0_rad = owned_array("FeedbackInput", "q_d0_rad", q_d0_rad, (N,), 0.0)
        self._dq_d0_rad_s = owned_array("FeedbackInput", "dq_d0_rad_s", dq_d0_rad_s, (N,), 0.0)
        self._jac_p = owned_array("FeedbackInput", "jac_p", jac_p, (3, N), 0.0)
        self._p_act_m = owned_array("FeedbackInput", "p_act_m", p_act_m, (3,), 0.0)
        self._dp_act_m_s = owned_array("FeedbackInput", "dp_act_m_s", dp_act_m_s, (3,), 0.0)
        self._p_0_m = owned_array("FeedbackInput", "p_0_m", p_0_m, (3,), 0.0)
        self._dp_0_m_s = owned_array("FeedbackInput", "dp_0_m_s", dp_0_m_s, (3,), 0.0)
        self._f_ref_n = owned_array("FeedbackInput", "f_ref_n", f_ref_n, (3,), 0.0)
        self.feedback_ok = True


class FeedbackOutput:
    """Per-tick output, filled in place by the strategy: the desired joints q_d (eq. 15), their rate, and
    tau_ff (eq. 16).

    The arrays are the framework's, made at construction (or handed in as float64 buffers of the field's
    shape, used as is): read-only properties a strategy writes into (``out.tau_ff_nm[:] = ...``) and cannot
    rebind (assigning raises :class:`AttributeError`). ``alpha`` is a plain attribute.

    Attributes:
        q_d_rad, dq_d_rad_s: desired master joints and rates (7,), rad, rad/s.
        tau_ff_nm: feed-forward force-feedback torque (7,), N m.
        alpha: the blending weight of eq. (14) this tick (1.0 when the strategy does not blend).
    """

    __slots__ = ("_q_d_rad", "_dq_d_rad_s", "_tau_ff_nm", "alpha")

    q_d_rad = array_field("q_d_rad", "Desired master joint angles q_d of eq. (15) (7,), rad.", "out")
    dq_d_rad_s = array_field("dq_d_rad_s", "Desired master joint velocities (7,), rad/s.", "out")
    tau_ff_nm = array_field("tau_ff_nm", "Feed-forward force-feedback torque of eq. (16) (7,), N m.", "out")

    def __init__(self, *, q_d_rad: np.ndarray | None = None, dq_d_rad_s: np.ndarray | None = None,
                 tau_ff_nm: np.ndarray | None = None) -> None:
        self._q_d_rad = owned_array("FeedbackOutput", "q_d_rad", q_d_rad, (N,), 0.0)
        self._dq_d_rad_s = owned_array("FeedbackOutput", "dq_d_rad_s", dq_d_rad_s, (N,), 0.0)
        self._tau_ff_nm = owned_array("FeedbackOutput", "tau_ff_nm", tau_ff_nm, (N,), 0.0)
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
    """A force-feedback strategy (C0–C3 of the paper's ablation, or a lab's own).

    ``reflects_force``: the strategy closes the force path (default True). The passivity layer
    (:mod:`exoframe.control.passivity`) scales the slave port's power by lambda_f when it does and by 0 when it
    does not: a strategy declaring no force path gets no energy budget, so whatever torque it adds beyond
    gravity may deliver no net energy to the operator (it cannot skip the layer)."""

    reflects_force: bool = True

    def __init__(self, config, context: FeedbackContext) -> None:
        self.config = config
        self.context = context

    def reset(self) -> None:
        """Clear internal state (e.g. the virtual-compliance filter) at engage / re-clutch."""

    @abstractmethod
    def compute(self, inp: FeedbackInput, out: FeedbackOutput) -> None:
        """Fill ``out`` from ``inp``. Must not allocate."""
