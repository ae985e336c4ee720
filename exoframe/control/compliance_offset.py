"""The compliant joint offset dq_ff of eq. (10)-(13), shared by the C2 and C3 strategies.

Per tick: e_F = F_ref - F_des (10, 11) -> virtual compliance dp_ff (12) -> dq_ff = J_p,h^+ dp_ff (13), and
its rate J_p,h^+ d(dp_ff)/dt (the J-dot term is neglected: it is second order in the small offset). The
arithmetic is one compiled pass, :func:`exoframe._kernels.compliance_offset.compliance_tick`: it is the
normative implementation of the control law (a Python oracle of it lives in ``tests/oracles/``).
"""

from __future__ import annotations

import numpy as np

from exoframe._kernels import compliance_offset as _k
from exoframe._kernels.common import entry
from exoframe.control.config import ControlConfig
from exoframe.control.desired_force import stacked_gains
from exoframe.control.virtual_compliance import discrete_matrices
from exoframe.kinds.feedback import FeedbackInput, FeedbackOutput


class ComplianceOffset:
    """Eq. (10)-(13) -- and for C3 eq. (14)-(15) -- as one compiled pass per tick, without allocation.

    After :meth:`update` / :meth:`tick`, ``joint_pair`` (2, n) holds scale * [dq_ff (rad), d(dq_ff)/dt (rad/s)]
    (``dq_ff_rad`` / ``ddq_ff_rad_s`` are views of its rows) and, when asked for, ``tau_ff_nm`` (n,) holds
    J_p,h^T F_ref (eq. 16). The coefficients come from ``cfg``: [K_f | C_f] of eq. (10), G = [Ad | Bd] of
    eq. (12) discretised at ``dt_s``, the bound, the pseudo-inverse's sigma_eps and lambda_max, and the eq. (14)
    switch's F_safe, hysteresis band and alpha values. The per-tick state (``x``, ``e_f``, ``clipped``,
    ``sigma_min``, ``damping_sq``, ``high_force``, ``switches``) is a named-index vector read by properties.

    Args:
        cfg: the control parameters.
        dt_s: tick period, s.
        n: number of master joints.
    """

    def __init__(self, cfg: ControlConfig, dt_s: float, n: int = 7) -> None:
        self.cfg = cfg
        self.n = n
        self.latch_origin = cfg.desired_force_origin == "engage"
        coef = np.zeros(_k.COEF_SHAPE)
        #: G = [Ad | Bd] (6, 9) of eq. (12) at this tick (a view of the kernel's coefficients)
        self.g = coef[_k.COEF_G:_k.COEF_G + 6]
        self.g[:] = discrete_matrices(cfg.array("m_a_kg"), cfg.array("c_a_n_s_per_m"), cfg.array("k_a_n_per_m"),
                                      dt_s, cfg.discretisation)
        coef[_k.COEF_KC:_k.COEF_KC + 3, :6] = stacked_gains(cfg.array("k_f_n_per_m"), cfg.array("c_f_n_s_per_m"))
        par = coef[_k.COEF_PAR]
        par[_k.PAR_DELTA_P_MAX] = cfg.delta_p_max_m
        par[_k.PAR_SIGMA_EPS] = cfg.pinv_sigma_eps
        par[_k.PAR_LAMBDA_MAX] = cfg.pinv_lambda_max
        par[_k.PAR_F_SAFE] = cfg.f_safe_n
        par[_k.PAR_HYSTERESIS] = cfg.hysteresis_n
        par[_k.PAR_ALPHA_LOW] = cfg.alpha_low
        par[_k.PAR_ALPHA_HIGH] = cfg.alpha_high
        self._coef = coef
        self._st = np.zeros(_k.ST_SIZE)
        self._prod = np.zeros((3, n))
        self.tau_ff_nm = self._prod[0]
        self.joint_pair = self._prod[1:]
        self.dq_ff_rad = self._prod[1]
        self.ddq_ff_rad_s = self._prod[2]
        #: the latched p_0 of eq. (10) (``desired_force_origin = "engage"``), m
        self.p_0 = np.zeros(3)
        self._dp_0 = np.zeros(3)
        self._latched = False
        z = np.zeros((5, n))  # q_d0 = 0 and the discarded q_d / dq_d / tau of update()
        self._scratch_joint = (z[0], z[0], z[1], z[2], z[3])
        self._tick = _k.compliance_tick
        self._tick_entry = entry(_k.compliance_tick)
        self._bound_inp = self._bound_out = None

    # state of the last tick ------------------------------------------------------------------------
    @property
    def x(self) -> list[float]:
        """[dp_ff (m), d(dp_ff)/dt (m/s)] after the last tick (six floats)."""
        return self._st[_k.ST_X:_k.ST_X + 6].tolist()

    @property
    def e_f(self) -> tuple[float, float, float]:
        """The last force error e_F (eq. 11), N."""
        return tuple(self._st[_k.ST_E_F:_k.ST_E_F + 3].tolist())

    @property
    def clipped(self) -> bool:
        """True when the last tick hit the |dp_ff| bound."""
        return bool(self._st[_k.ST_CLIPPED])

    @property
    def sigma_min(self) -> float:
        """Smallest singular value of J_p,h (a lower bound when no damping was needed), m/rad."""
        return float(self._st[_k.ST_SIGMA_MIN])

    @property
    def damping_sq(self) -> float:
        """lambda^2 of the last pseudo-inverse, (m/rad)^2."""
        return float(self._st[_k.ST_DAMPING_SQ])

    @property
    def high_force(self) -> bool:
        """The eq. (14) switch's latched state (C3)."""
        return bool(self._st[_k.ST_HIGH])

    @property
    def switches(self) -> int:
        """Changes of alpha since the last reset (C3)."""
        return int(self._st[_k.ST_SWITCHES])

    def reset(self) -> None:
        """Zero the filter, the alpha switch and the outputs; forget the latched p_0 (re-latched next tick)."""
        self._st.fill(0.0)
        self._prod.fill(0.0)
        self._latched = False

    # per tick --------------------------------------------------------------------------------------
    def _cartesian(self, inp: FeedbackInput) -> tuple:
        """(F_ref, p_act, dp_act, p_0, dp_0) for the kernel; p_0 latched at the first tick when asked."""
        if self.latch_origin:
            if not self._latched:
                self.p_0[:] = inp.p_act_m
                self._latched = True
            return inp.f_ref_n, inp.p_act_m, inp.dp_act_m_s, self.p_0, self._dp_0
        return inp.f_ref_n, inp.p_act_m, inp.dp_act_m_s, inp.p_0_m, inp.dp_0_m_s

    def update(self, inp: FeedbackInput, scale: float = 1.0, tau: bool = False) -> None:
        """One tick of eq. (10)-(13) from ``inp``; the joint offsets are multiplied by ``scale``.

        ``tau``: also fill ``tau_ff_nm`` (else zero)."""
        self._tick(self._cartesian(inp), inp.jac_p, self._coef, self._st, float(scale), False, bool(tau),
                   self._scratch_joint, self._prod)

    def tick(self, inp: FeedbackInput, out: FeedbackOutput, blend: bool, tau: bool) -> None:
        """A whole C2 (``blend`` False: scale 1) or C3 (``blend`` True) tick straight into ``out``:
        q_d = q_d0 + scale dq_ff, dq_d = dq_d0 + scale ddq_ff, tau_ff = J^T F_ref if ``tau`` else 0, and
        ``out.alpha`` (C3: eq. 14; C2: 0)."""
        if inp is not self._bound_inp or out is not self._bound_out:
            self._bind(inp, out)
        if self.latch_origin and not self._latched:
            self.p_0[:] = inp.p_act_m
            self._latched = True
        self._bound_tick(self._bound_cart, self._bound_jac, self._coef, self._st, 1.0, blend, tau,
                         self._bound_joint, self._prod)
        out.alpha = self._st[_k.ST_ALPHA] if blend else 0.0

    def _bind(self, inp: FeedbackInput, out: FeedbackOutput) -> None:
        """Bind :meth:`tick` to the arrays of this record pair, once (a strategy is given the same records
        every tick). The framework's records own float64 arrays of fixed shape that no plugin can rebind, so
        for them the kernel's machine-code entry is safe (no per-call type resolution, no per-tick tuple);
        any other object goes through the type-checking dispatcher."""
        self._bound_inp, self._bound_out = inp, out
        p_0, dp_0 = (self.p_0, self._dp_0) if self.latch_origin else (inp.p_0_m, inp.dp_0_m_s)
        self._bound_cart = (inp.f_ref_n, inp.p_act_m, inp.dp_act_m_s, p_0, dp_0)
        self._bound_jac = inp.jac_p
        self._bound_joint = (inp.q_d0_rad, inp.dq_d0_rad_s, out.q_d_rad, out.dq_d_rad_s, out.tau_ff_nm)
        records = isinstance(inp, FeedbackInput) and isinstance(out, FeedbackOutput)
        self._bound_tick = self._tick_entry if records and inp.jac_p.shape == (3, self.n) else self._tick


def force_reflection_torque(jac_p: np.ndarray, f_ref_n: np.ndarray, out: np.ndarray) -> np.ndarray:
    """tau_ff = J_p,h(q_h)^T F_ref (the force-rendering torque of eq. 16), N m, into ``out`` (n,)."""
    np.dot(f_ref_n, jac_p, out=out)
    return out
