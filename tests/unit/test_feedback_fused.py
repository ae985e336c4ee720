"""The fused per-tick ComplianceOffset.update equals its building blocks (eq. 10-13) stepped one by one."""

import numpy as np
import pytest

from exoframe.control.compliance_offset import ComplianceOffset
from exoframe.control.config import ControlConfig
from exoframe.control.desired_force import DesiredForce
from exoframe.control.pseudo_inverse import DampedPseudoInverse
from exoframe.control.virtual_compliance import VirtualCompliance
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
        off.update(inp, scale, None, tau=k % 2 == 0)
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
        assert off.e_f == e
        assert off.compliance.x == vc.x and off.compliance.clipped == vc.clipped
        assert (off.pinv.sigma_min, off.pinv.damping_sq) == (pinv.sigma_min, pinv.damping_sq)
        assert np.array_equal(off.joint_pair, pair)
        if k % 2 == 0:
            assert np.allclose(off.tau_ff_nm, inp.jac_p.T @ inp.f_ref_n, rtol=1e-12, atol=1e-12)
        else:
            assert not off.tau_ff_nm.any()
        clipped += vc.clipped
        damped += pinv.damping_sq > 0
    if overrides.get("delta_p_max_m"):
        assert clipped > 0
    assert damped > 0
