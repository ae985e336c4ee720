"""The compiled per-tick ComplianceOffset (the normative control law) equals the test oracle's building
blocks (eq. 10-15, ``tests/oracles/control_law.py``) stepped one by one."""

import numpy as np
import pytest
from oracles.control_law import DampedPseudoInverse, DesiredForce, VirtualCompliance

from exoframe.control.compliance_offset import ComplianceOffset
from exoframe.control.config import ControlConfig
from exoframe.kinds.feedback import FeedbackInput


@pytest.mark.parametrize("overrides", [
    {},
    {"delta_p_max_m": 0.0003},  # the bound and anti-windup are hit
    {"k_f_n_per_m": [[50, 5, 0], [5, 50, 1], [0, 1, 40]], "desired_force_origin": "input"},
    {"m_a_kg": [[1, 0.2, 0], [0.2, 1, 0], [0, 0, 1]], "delta_p_max_m": 0.0003, "discretisation": "backward-euler"},
    {"pinv_sigma_eps": 0.5},  # the damped branch
])
def test_fused_update_matches_components(overrides):
    cfg = ControlConfig(**overrides)
    dt = 1e-3
    off = ComplianceOffset(cfg, dt)
    df = DesiredForce(cfg.array("k_f_n_per_m"), cfg.array("c_f_n_s_per_m"))
    vc = VirtualCompliance(cfg.array("m_a_kg"), cfg.array("c_a_n_s_per_m"), cfg.array("k_a_n_per_m"), dt,
                           cfg.delta_p_max_m, cfg.discretisation)
    pinv = DampedPseudoInverse(7, cfg.pinv_sigma_eps, cfg.pinv_lambda_max)
    pair = np.zeros((2, 7))
    rng = np.random.default_rng(3)
    inp = FeedbackInput()
    p_0 = None
    clipped = damped = 0
    for k in range(400):
        inp.jac_p[:] = rng.normal(size=(3, 7)) * (0.3 if k % 5 else 0.01)
        if k % 17 == 3:
            inp.jac_p[2] = inp.jac_p[1]  # exactly singular
        for name, s in (("p_act_m", 0.01), ("dp_act_m_s", 0.1), ("p_0_m", 0.01), ("dp_0_m_s", 0.1)):
            getattr(inp, name)[:] = rng.normal(size=3) * s
        inp.f_ref_n[:] = rng.normal(size=3) * (10.0 if (k // 50) % 2 else 0.5)
        scale = (0.15, 0.75, 1.0)[k % 3]
        off.update(inp, scale, tau=k % 2 == 0)
        # the same tick through the components
        if cfg.desired_force_origin == "engage":
            p_0 = inp.p_act_m.tolist() if p_0 is None else p_0
            p0, dp0 = p_0, [0.0, 0.0, 0.0]
        else:
            p0, dp0 = inp.p_0_m.tolist(), inp.dp_0_m_s.tolist()
        e = df.error3(inp.f_ref_n.tolist(), inp.p_act_m.tolist(), inp.dp_act_m_s.tolist(), p0, dp0)
        vc.step3(*e)
        pinv.update(inp.jac_p)
        pinv.apply_pair(vc.x[:3], vc.x[3:], scale, pair)
        # the same arithmetic in another order of summation: equal to round-off
        assert np.allclose(off.e_f, e, rtol=1e-12, atol=1e-12)
        assert np.allclose(off.x, vc.x, rtol=1e-9, atol=1e-15) and off.clipped == vc.clipped
        # (an exactly singular J: sigma_min is sqrt of a round-off-sized eigenvalue, ~1e-8 either way)
        assert off.sigma_min == pytest.approx(pinv.sigma_min, rel=1e-9, abs=1e-7)
        assert off.damping_sq == pytest.approx(pinv.damping_sq, rel=1e-9, abs=1e-15)
        assert np.allclose(off.joint_pair, pair, rtol=1e-8, atol=1e-13)
        if k % 2 == 0:
            assert np.allclose(off.tau_ff_nm, inp.jac_p.T @ inp.f_ref_n, rtol=1e-12, atol=1e-12)
        else:
            assert not off.tau_ff_nm.any()
        clipped += vc.clipped
        damped += pinv.damping_sq > 0
    if overrides.get("delta_p_max_m"):
        assert clipped > 0
    assert damped > 0


@pytest.mark.parametrize("hysteresis", [0.0, 0.6])
def test_blend_tick_matches_eq14_15_from_the_components(hysteresis):
    """C3's compiled tick: alpha from ForceTriggeredAlpha, q_d from blend_reference, tau_ff = J^T F_ref."""
    from oracles.control_law import ForceTriggeredAlpha, blend_reference

    from exoframe.kinds.feedback import FeedbackOutput

    cfg = ControlConfig(hysteresis_n=hysteresis)
    off = ComplianceOffset(cfg, 1e-3)
    ref = ComplianceOffset(cfg, 1e-3)
    alpha = ForceTriggeredAlpha(cfg.f_safe_n, cfg.alpha_low, cfg.alpha_high, cfg.hysteresis_n)
    rng = np.random.default_rng(5)
    inp, out = FeedbackInput(), FeedbackOutput()
    q_d, dq_d = np.zeros(7), np.zeros(7)
    seen = set()
    for k in range(600):
        inp.jac_p[:] = rng.normal(size=(3, 7)) * 0.3
        inp.p_act_m[:] = rng.normal(size=3) * 0.01
        inp.dp_act_m_s[:] = rng.normal(size=3) * 0.1
        inp.q_d0_rad[:] = rng.normal(size=7)
        inp.dq_d0_rad_s[:] = rng.normal(size=7)
        inp.f_ref_n[:] = [0.0, 0.0, 2.0 + 0.5 * np.sin(k * 0.05) + rng.normal(0, 0.2)]  # around F_safe
        off.tick(inp, out, True, True)
        a = alpha.update(inp.f_ref_n)
        ref.update(inp, 1.0 - a, True)
        blend_reference(a, inp.q_d0_rad, ref.dq_ff_rad / (1.0 - a), q_d)
        np.add(inp.dq_d0_rad_s, ref.ddq_ff_rad_s, out=dq_d)
        assert out.alpha == a and off.switches == alpha.switches
        assert np.allclose(out.q_d_rad, q_d, rtol=1e-10, atol=1e-12)
        assert np.allclose(out.dq_d_rad_s, dq_d, rtol=1e-10, atol=1e-12)
        assert np.allclose(out.tau_ff_nm, inp.jac_p.T @ inp.f_ref_n, rtol=1e-12, atol=1e-12)
        seen.add(a)
    assert seen == {cfg.alpha_low, cfg.alpha_high}
    assert alpha.switches > 0
