"""The four built-in feedback strategies (C0-C3) on the FeedbackStrategy API."""

import importlib
import tomllib
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from exoframe.bench.feedback import bench_feedback
from exoframe.builtin.strategies import STRATEGIES, make_strategy
from exoframe.control.config import ControlConfig
from exoframe.kinds.feedback import FeedbackInput, FeedbackOutput, FeedbackStrategy

ROOT = Path(__file__).resolve().parents[2]


def make_input(rng):
    inp = FeedbackInput()
    inp.q_d0_rad[:] = rng.normal(size=7)
    inp.dq_d0_rad_s[:] = rng.normal(size=7)
    inp.jac_p[:, :] = rng.normal(size=(3, 7)) * 0.3
    inp.p_act_m[:] = [0.3, 0.1, -0.2]
    inp.f_ref_n[:] = [0.4, -0.3, 0.2]  # |F_ref| ~ 0.54 N < F_safe
    return inp


def test_entry_points_declared_and_loadable():
    eps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"]["exoframe.feedback"]
    for name in ("none", "force-reflection", "virtual-compliance", "force-blend"):
        mod, attr = eps[name].split(":")
        cls = getattr(importlib.import_module(mod), attr)
        assert issubclass(cls, FeedbackStrategy)
        assert STRATEGIES[name] == (mod, attr)
        cls.Config.model_validate({})


def test_configs_reject_unknown_fields():
    cls = make_strategy("force-blend").Config
    with pytest.raises(Exception, match="extra"):
        cls.model_validate({"bogus": 1})
    with pytest.raises(Exception, match="unknown control field"):
        cls.model_validate({"control": {"k_a": 1}})
    with pytest.raises(Exception, match="positive definite"):
        make_strategy("force-blend", config={"control": {"k_a_n_per_m": -5}})


@pytest.mark.parametrize("name", list(STRATEGIES))
def test_stale_feedback_adds_nothing(name):
    rng = np.random.default_rng(0)
    s = make_strategy(name)
    inp, out = make_input(rng), FeedbackOutput()
    for _ in range(5):
        s.compute(inp, out)
    inp.feedback_ok = False
    s.compute(inp, out)
    assert np.array_equal(out.q_d_rad, inp.q_d0_rad)
    assert np.array_equal(out.dq_d_rad_s, inp.dq_d0_rad_s)
    assert not out.tau_ff_nm.any()


def test_c1_reflects_jacobian_transpose_force():
    rng = np.random.default_rng(1)
    s, inp, out = make_strategy("force-reflection"), make_input(rng), FeedbackOutput()
    s.compute(inp, out)
    assert np.allclose(out.tau_ff_nm, inp.jac_p.T @ inp.f_ref_n)
    assert np.array_equal(out.q_d_rad, inp.q_d0_rad)


def test_c2_settles_at_the_compliance_equilibrium():
    """Held F_ref, master at p_0: dp_ff -> K_a^-1 F_ref, dq_ff -> pinv(J) dp_ff (eq. 12-13 at rest)."""
    rng = np.random.default_rng(2)
    k_a = np.diag([400.0, 600.0, 800.0])
    s = make_strategy("virtual-compliance", config={"control": {"k_a_n_per_m": np.diag(k_a).tolist(),
                                                                "k_f_n_per_m": 0.0}})
    inp, out = make_input(rng), FeedbackOutput()
    for _ in range(3000):
        s.compute(inp, out)
    dp = np.linalg.solve(k_a, inp.f_ref_n)
    assert np.allclose(out.q_d_rad - inp.q_d0_rad, np.linalg.pinv(inp.jac_p) @ dp, atol=1e-9)
    assert np.allclose(out.dq_d_rad_s, inp.dq_d0_rad_s, atol=1e-9)
    assert np.allclose(out.tau_ff_nm, inp.jac_p.T @ inp.f_ref_n)  # cumulative ablation: C2 keeps tau_ff
    s2 = make_strategy("virtual-compliance", config={"include_force_reflection": False})
    s2.compute(inp, out)
    assert not out.tau_ff_nm.any()


def test_c2_desired_force_pulls_toward_the_engage_pose():
    """Free space (F_ref = 0), master displaced from the latched p_0: e_F = -K_f (p - p_0)."""
    s = make_strategy("virtual-compliance")
    cfg = ControlConfig()
    inp, out = FeedbackInput(), FeedbackOutput()
    inp.jac_p[:, :3] = np.eye(3)
    s.compute(inp, out)  # latches p_0 = 0
    inp.p_act_m[:] = [0.0, 0.0, 0.01]
    for _ in range(4000):
        s.compute(inp, out)
    k_f, k_a = cfg.array("k_f_n_per_m")[2, 2], cfg.array("k_a_n_per_m")[2, 2]
    assert out.q_d_rad[2] == pytest.approx(-k_f * 0.01 / k_a, rel=1e-6)


@pytest.mark.parametrize("force, alpha", [(0.5, 0.85), (5.0, 0.25)])
def test_c3_blends_the_c2_offset_with_eq14_weight(force, alpha):
    """Same inputs to C2 and C3: C3's offset is (1 - alpha) times C2's (eq. 15)."""
    rng = np.random.default_rng(3)
    c2, c3 = make_strategy("virtual-compliance"), make_strategy("force-blend")
    inp = make_input(rng)
    inp.f_ref_n[:] = [0.0, 0.0, force]
    o2, o3 = FeedbackOutput(), FeedbackOutput()
    for k in range(200):
        inp.p_act_m[2] = 0.01 * np.sin(k / 30)
        inp.dp_act_m_s[2] = 0.01 / 30e-3 * np.cos(k / 30)
        c2.compute(inp, o2)
        c3.compute(inp, o3)
        assert o3.alpha == alpha
        assert np.allclose(o3.q_d_rad - inp.q_d0_rad, (1 - alpha) * (o2.q_d_rad - inp.q_d0_rad), atol=1e-12)
        assert np.allclose(o3.dq_d_rad_s - inp.dq_d0_rad_s, (1 - alpha) * (o2.dq_d_rad_s - inp.dq_d0_rad_s),
                           atol=1e-12)
        assert np.allclose(o3.tau_ff_nm, inp.jac_p.T @ inp.f_ref_n)


def test_coupled_matrices_take_the_general_path_and_agree():
    """A non-diagonal (but SPD) M_a couples the axes; compare with a hand-rolled ZOH filter."""
    from exoframe.control.virtual_compliance import continuous_matrices, discretise

    m = [[1.0, 0.2, 0.0], [0.2, 1.0, 0.1], [0.0, 0.1, 1.0]]
    s = make_strategy("virtual-compliance", config={"control": {"m_a_kg": m, "k_f_n_per_m": 0.0,
                                                                "c_f_n_s_per_m": 0.0}})
    assert np.count_nonzero(s.offset.g[:3, 3:6] - np.diag(np.diag(s.offset.g[:3, 3:6]))) > 0  # coupled
    inp, out = FeedbackInput(), FeedbackOutput()
    inp.jac_p[:, :3] = np.eye(3)
    inp.f_ref_n[:] = [1.0, -2.0, 0.5]
    cfg = ControlConfig()
    ad, bd = discretise(*continuous_matrices(np.array(m), cfg.array("c_a_n_s_per_m"), cfg.array("k_a_n_per_m")),
                        1e-3)
    x = np.zeros(6)
    for _ in range(50):
        s.compute(inp, out)
        x = ad @ x + bd @ inp.f_ref_n
    assert np.allclose(out.q_d_rad[:3], x[:3], atol=1e-13)


@pytest.mark.parametrize("name", list(STRATEGIES))
def test_no_memory_growth_per_tick(name):
    rng = np.random.default_rng(4)
    s, inp, out = make_strategy(name), make_input(rng), FeedbackOutput()
    for _ in range(50):
        s.compute(inp, out)
    tracemalloc.start()
    before, _ = tracemalloc.get_traced_memory()
    tracemalloc.reset_peak()
    for k in range(2000):
        inp.f_ref_n[2] = 4.0 * np.sin(k * 1e-2)  # crosses F_safe: every branch
        s.compute(inp, out)
    after, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert after - before < 512, "memory grows per tick"
    assert peak - before < 2048, "a tick allocates large temporaries"


def test_bench_feedback_reports_each_strategy():
    r = bench_feedback(200)
    assert set(r) == set(STRATEGIES)
    for stats in r.values():
        assert 0 < stats["p50_us"] <= stats["p99_us"]
