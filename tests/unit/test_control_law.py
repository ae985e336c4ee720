"""Control-law pieces (eq. 6, 7, 10-15) against independent computations: the library's maths functions,
and the test oracle's per-equation classes (``tests/oracles/control_law.py``) that the compiled tick is
checked against in ``test_feedback_fused.py``."""

import numpy as np
import pytest
import scipy.linalg
from oracles.control_law import (
    DampedPseudoInverse,
    DesiredForce,
    ForceTriggeredAlpha,
    VirtualCompliance,
    blend_reference,
)
from scipy.integrate import solve_ivp

from exoframe.control.blending import high_force
from exoframe.control.desired_force import force_error3, stacked_gains
from exoframe.control.force_reference import force_reference, slave_joint_torque
from exoframe.control.matrix_exp import expm
from exoframe.control.pseudo_inverse import damped_inverse_sym3, smallest_eigenvalue_sym3
from exoframe.control.virtual_compliance import bound_offset, continuous_matrices, discrete_matrices, discretise

RNG = np.random.default_rng(1234)


def random_spd(rng, lo=0.1, hi=100.0, diagonal=False):
    eig = np.exp(rng.uniform(np.log(lo), np.log(hi), 3))
    if diagonal:
        return np.diag(eig)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q @ np.diag(eig) @ q.T


def test_force_reference_scales_and_drops_nan():
    out = np.zeros(3)
    force_reference(0.5, np.array([2.0, -4.0, 6.0]), out)
    assert out.tolist() == [1.0, -2.0, 3.0]
    force_reference(0.5, np.array([np.nan, 1.0, 1.0]), out)
    assert out.tolist() == [0.0, 0.0, 0.0]


def test_slave_joint_torque_is_jacobian_transpose():
    j = RNG.normal(size=(3, 7))
    f = RNG.normal(size=3)
    out = np.zeros(7)
    slave_joint_torque(j, f, out)
    assert np.allclose(out, [sum(j[r, c] * f[r] for r in range(3)) for c in range(7)])


def test_force_error_matches_eq_10_11():
    k, c = random_spd(RNG), random_spd(RNG)
    k[0, 1] = k[1, 0] = k[0, 1]  # keep symmetric
    df = DesiredForce(k, c)
    f, p, v, p0, v0 = (RNG.normal(size=3) for _ in range(5))
    out = np.zeros(3)
    df.error(f, p, v, p0, v0, out)
    expected = f - (k.dot(p - p0) + c.dot(v - v0))
    assert np.allclose(out, expected)
    df.desired(p, v, p0, v0, out)
    assert np.allclose(out, f - expected)
    # the library's form, as the compiled tick reads it: [K_f | C_f] rows at an offset of a bigger array
    kc = np.zeros((5, 9))
    kc[2:5, :6] = stacked_gains(k, c)
    assert np.allclose(force_error3(kc, 2, f, p, v, p0, v0), expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_expm_matches_scipy(seed):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(9, 9)) * rng.uniform(0.01, 30)
    assert np.allclose(expm(a), scipy.linalg.expm(a), rtol=1e-9, atol=1e-9 * np.abs(scipy.linalg.expm(a)).max())


@pytest.mark.parametrize("diagonal", [True, False])
def test_zoh_is_exact_against_ode_solution(diagonal):
    """A held input over many ticks: the ZOH filter lands on the continuous solution of eq. (12)."""
    rng = np.random.default_rng(7 if diagonal else 8)
    m, c, k = (random_spd(rng, 0.5, 20.0, diagonal) for _ in range(3))
    dt = 2e-3
    vc = VirtualCompliance(m, c, k, dt, delta_p_max_m=1e9)
    e = rng.normal(size=3) * 5
    n = 150
    for _ in range(n):
        vc.step(e)
    a, b = continuous_matrices(m, c, k)
    sol = solve_ivp(lambda t, x: a @ x + b @ e, (0, n * dt), np.zeros(6), rtol=1e-11, atol=1e-13)
    assert np.allclose(vc.x, sol.y[:, -1], rtol=1e-6, atol=1e-10)


def test_backward_euler_converges_to_the_same_equilibrium():
    m, c, k = np.eye(3), 40 * np.eye(3), np.diag([100.0, 400.0, 900.0])
    e = np.array([3.0, -2.0, 1.0])
    vc = VirtualCompliance(m, c, k, 1e-3, 1e9, method="backward-euler")
    for _ in range(10000):  # slowest pole -2.7 /s: 10 s leaves e^-27
        vc.step(e)
    assert np.allclose(vc.delta_p_m, np.linalg.solve(k, e), rtol=1e-6)
    assert np.allclose(vc.delta_v_m_s, 0, atol=1e-8)


@pytest.mark.parametrize("method", ["zoh", "backward-euler"])
def test_stable_for_random_positive_parameters_and_tick_rates(method):
    """Over random SPD M_a, C_a, K_a (five decades) and dt from 0.1 ms to 0.1 s: |eig(Ad)| < 1, and a
    free response decays; explicit Euler, for contrast, blows up on some of the same draws."""
    rng = np.random.default_rng(42)
    explicit_unstable = 0
    for trial in range(150):
        m, c, k = (random_spd(rng, 1e-2, 1e3, diagonal=trial % 3 == 0) for _ in range(3))
        dt = float(np.exp(rng.uniform(np.log(1e-4), np.log(0.1))))
        a, b = continuous_matrices(m, c, k)
        ad, _ = discretise(a, b, dt, method)
        rho = np.max(np.abs(np.linalg.eigvals(ad)))
        assert rho < 1.0, (trial, method, dt, rho)
        explicit_unstable += np.max(np.abs(np.linalg.eigvals(np.eye(6) + dt * a))) > 1.0
        vc = VirtualCompliance(m, c, k, dt, delta_p_max_m=0.05, method=method)
        vc.x[:] = list(rng.normal(size=6) * 0.01)
        for _ in range(20):
            vc.step3(*(rng.normal(size=3) * 100))
            assert np.linalg.norm(vc.x[:3]) <= 0.05 * (1 + 1e-12)
    assert explicit_unstable > 20  # the test would catch a naive discretisation


def test_bound_holds_and_does_not_wind_up():
    vc = VirtualCompliance(np.eye(3), 20 * np.eye(3), 50 * np.eye(3), 1e-3, delta_p_max_m=0.01)
    e = np.array([0.0, 0.0, -1000.0])  # would settle at -20 m without the bound
    for _ in range(3000):
        vc.step(e)
        assert np.linalg.norm(vc.delta_p_m) <= 0.01 + 1e-15
    assert vc.clipped and vc.delta_p_m[2] == pytest.approx(-0.01)
    assert vc.delta_v_m_s[2] >= -1e-12  # no outward velocity stored against the bound
    for _ in range(6000):  # input removed: returns to zero (slowest pole -2.9 /s)
        vc.step(np.zeros(3))
    assert np.linalg.norm(vc.delta_p_m) < 1e-8


def test_smallest_eigenvalue_closed_form():
    for _ in range(200):
        a = RNG.normal(size=(3, 3))
        s = a @ a.T * RNG.uniform(1e-4, 10)
        assert smallest_eigenvalue_sym3(s) == pytest.approx(np.linalg.eigvalsh(s)[0], abs=1e-9 * np.abs(s).max())
    assert smallest_eigenvalue_sym3(np.diag([3.0, 1.0, 2.0])) == pytest.approx(1.0)
    assert smallest_eigenvalue_sym3(2.0 * np.eye(3)) == pytest.approx(2.0)


def test_damped_pseudo_inverse_against_svd():
    eps, lam = 0.05, 0.04
    pinv = DampedPseudoInverse(7, eps, lam)
    out = np.zeros(7)
    for trial in range(100):
        u, _ = np.linalg.qr(RNG.normal(size=(3, 3)))
        v, _ = np.linalg.qr(RNG.normal(size=(7, 7)))
        sig = np.sort(RNG.uniform(0.2, 1.0, 3))[::-1]
        if trial % 2:
            sig[2] = RNG.uniform(0.0, eps)  # near singular
        j = u @ np.diag(sig) @ v[:3, :]
        pinv.update(j)
        lam2 = 0.0 if sig[2] >= eps else lam ** 2 * (1 - (sig[2] / eps) ** 2)
        expected = v[:3, :].T @ np.diag(sig / (sig ** 2 + lam2)) @ u.T
        assert pinv.damping_sq == pytest.approx(lam2, abs=1e-10)
        assert np.allclose(pinv.matrix(), expected, atol=1e-8)
        if sig[2] >= eps:
            assert np.allclose(pinv.matrix(), np.linalg.pinv(j), atol=1e-9)
        d = RNG.normal(size=3)
        pinv.apply(d, out)
        assert np.allclose(out, expected @ d, atol=1e-8)
        # with lambda_max >= eps / sqrt(2) the damped gain sigma / (sigma^2 + lambda^2) never exceeds 1 / eps
        assert np.linalg.norm(pinv.matrix(), 2) <= 1 / eps + 1e-9


def test_damped_pseudo_inverse_of_a_rank_deficient_jacobian_is_finite():
    pinv = DampedPseudoInverse(7, 0.04, 0.04)
    j = np.zeros((3, 7))
    j[2, 0] = 1.0  # rank 1
    pinv.update(j)
    assert pinv.sigma_min == 0.0 and pinv.damping_sq == pytest.approx(0.04 ** 2)
    pinv.update(np.zeros((3, 7)))
    out = np.zeros(7)
    pinv.apply(np.ones(3), out)
    assert np.all(np.isfinite(out)) and np.allclose(out, 0)


def test_alpha_is_exactly_eq14_without_hysteresis():
    a = ForceTriggeredAlpha(2.0)
    assert a.update(np.array([0.0, 0.0, 1.999])) == 0.85
    assert a.update(np.array([0.0, 2.0, 0.0])) == 0.25  # at F_safe: >=
    assert a.update(np.array([1.2, 1.6, 0.0])) == 0.25  # norm exactly 2
    assert a.update(np.array([1.99, 0.0, 0.0])) == 0.85


def test_hysteresis_band_stops_chatter_at_the_threshold():
    t = np.arange(2000) * 1e-3
    # a contact force hovering at F_safe with sensor noise
    f = 2.0 + 0.2 * np.sin(2 * np.pi * 3 * t) + np.random.default_rng(0).normal(0, 0.1, t.size)
    plain, banded = ForceTriggeredAlpha(2.0), ForceTriggeredAlpha(2.0, hysteresis_n=0.6)
    v = np.zeros(3)
    for x in f:
        v[2] = x
        plain.update(v)
        banded.update(v)
    assert plain.switches > 50
    assert banded.switches <= 2
    with pytest.raises(ValueError, match="hysteresis"):
        ForceTriggeredAlpha(2.0, hysteresis_n=2.0)


def test_blend_is_eq15():
    q0, dq = RNG.normal(size=7), RNG.normal(size=7)
    out = np.zeros(7)
    for alpha in (0.85, 0.25, 0.0, 1.0):
        blend_reference(alpha, q0, dq, out)
        assert np.allclose(out, alpha * q0 + (1 - alpha) * (q0 + dq))


def test_discrete_matrices_stack_ad_and_bd():
    m, c, k = np.eye(3), 30 * np.eye(3), np.diag([100.0, 200.0, 300.0])
    ad, bd = discretise(*continuous_matrices(m, c, k), 2e-3, "backward-euler")
    np.testing.assert_array_equal(discrete_matrices(m, c, k, 2e-3, "backward-euler"), np.hstack([ad, bd]))


def test_bound_offset_clips_to_the_ball_and_drops_only_outward_velocity():
    p0, p1, p2, v0, v1, v2, clipped = bound_offset(0.3, 0.4, 0.0, 1.0, 0.0, 0.5, 0.1)  # |p| = 0.5
    assert clipped and np.hypot(p0, p1) == pytest.approx(0.1) and p2 == 0.0
    n = np.array([0.6, 0.8, 0.0])
    assert np.dot([v0, v1, v2], n) == pytest.approx(0.0, abs=1e-15)  # outward part removed
    assert v2 == 0.5  # the tangential part kept
    _, _, _, w0, w1, _, _ = bound_offset(0.3, 0.4, 0.0, -1.0, 0.0, 0.0, 0.1)  # moving inward: kept
    assert (w0, w1) == (-1.0, 0.0)
    assert bound_offset(0.01, 0.0, 0.0, 1.0, 1.0, 1.0, 0.1) == (0.01, 0.0, 0.0, 1.0, 1.0, 1.0, False)


def test_high_force_switch_with_and_without_band():
    assert not high_force(1.999, False, 2.0, 0.0) and high_force(2.0, False, 2.0, 0.0)
    assert high_force(1.5, True, 2.0, 0.6)  # inside the band: stays high
    assert not high_force(1.39, True, 2.0, 0.6)


def test_damped_inverse_sym3_inverts_jjt_plus_damping():
    rng = np.random.default_rng(9)
    for scale in (1.0, 0.01):  # undamped, then damped
        j = rng.normal(size=(3, 7)) * scale
        m = j @ j.T
        sigma, d, i00, i01, i02, i11, i12, i22 = damped_inverse_sym3(m[0, 0], m[0, 1], m[0, 2], m[1, 1],
                                                                     m[1, 2], m[2, 2], 0.04, 0.04)
        inv = np.array([[i00, i01, i02], [i01, i11, i12], [i02, i12, i22]])
        np.testing.assert_allclose(inv @ (m + d * np.eye(3)), np.eye(3), atol=1e-9)
        s_min = np.linalg.svd(j, compute_uv=False)[-1]
        if d > 0:
            assert sigma == pytest.approx(s_min, rel=1e-9)
        else:
            assert 0.04 <= sigma <= s_min * (1 + 1e-12)
