"""The exo model's dynamics (eq. 1-3) against independent computations from the D-H chain."""

import numpy as np
import pinocchio as pin
import pytest

from exoframe.exo import dh
from exoframe.exo.mass_properties import ARM_BODIES
from exoframe.exo.model import ExoModel
from exoframe.exo.potential import body_frames, gravity_from_potential_nm

RNG = np.random.default_rng(7)


@pytest.fixture(scope="module")
def exo():
    return ExoModel(339.0, 256.0)


def _case(exo):
    upper, fore = RNG.uniform(280, 380), RNG.uniform(220, 300)
    q = RNG.uniform(exo.q_min_rad, exo.q_max_rad)
    return upper, fore, q


def test_gravity_is_the_gradient_of_the_potential_eq2_3(exo):
    for passive in (None, RNG.uniform(dh.PASSIVE_LOWER, dh.PASSIVE_UPPER)):
        for _ in range(25):
            upper, fore, q = _case(exo)
            exo.set_arm_lengths_mm(upper, fore)
            exo.set_passive(np.zeros(6) if passive is None else passive)
            g_ref = gravity_from_potential_nm(q, upper / 1000, fore / 1000, passive)
            np.testing.assert_allclose(exo.gravity(q), g_ref, atol=2e-6)
            exo.update(q)
            np.testing.assert_allclose(exo.gravity_nm, g_ref, atol=2e-6)
    exo.set_passive(np.zeros(6))


def test_gravity_magnitude_is_physical(exo):
    """Arm straight out forward (shoulder flexed 90 deg): J1 carries sum m_i g x_ci, the elbow only the forearm."""
    exo.set_arm_lengths_mm(339, 256)
    q = np.zeros(7)
    q[0] = np.pi / 2
    g = exo.gravity(q)
    total = sum(b.mass_kg for b in ARM_BODIES)
    assert 3.0 < total < 7.0
    # moment arm between 0.1 m and the full reach
    assert 9.81 * total * 0.1 < abs(g[0]) < 9.81 * total * 0.67
    assert abs(g[3]) < abs(g[0])
    # hanging straight down: no gravity torque at all
    np.testing.assert_allclose(exo.gravity(np.zeros(7)), 0.0, atol=1e-9)


def _kinetic_energy_fd(q, dq, upper_m, fore_m, h=1e-6):
    """T = 1/2 sum (m |v_c|^2 + w^T I w) from finite differences of the D-H body frames."""
    fp = body_frames(q + h * dq, upper_m, fore_m)
    fm = body_frames(q - h * dq, upper_m, fore_m)
    f0 = body_frames(q, upper_m, fore_m)
    t = 0.0
    for b in ARM_BODIES:
        c = np.asarray(b.com_m)
        vp = fp[b.link][:3, 3] + fp[b.link][:3, :3] @ c
        vm = fm[b.link][:3, 3] + fm[b.link][:3, :3] @ c
        v = (vp - vm) / (2 * h)
        w = pin.log3(fp[b.link][:3, :3] @ fm[b.link][:3, :3].T) / (2 * h)
        r = f0[b.link][:3, :3]
        i_world = r @ b.inertia_kg_m2() @ r.T
        t += 0.5 * (b.mass_kg * v @ v + w @ i_world @ w)
    return t


def test_mass_matrix_gives_the_kinetic_energy(exo):
    for _ in range(20):
        upper, fore, q = _case(exo)
        dq = RNG.normal(size=7)
        exo.set_arm_lengths_mm(upper, fore)
        m = exo.mass_matrix(q)
        np.testing.assert_allclose(m, m.T, atol=0)
        assert np.linalg.eigvalsh(m).min() > 0
        t_ref = _kinetic_energy_fd(q, dq, upper / 1000, fore / 1000)
        assert 0.5 * dq @ m @ dq == pytest.approx(t_ref, rel=1e-6)


def test_mdot_minus_2c_is_skew_symmetric(exo):
    h = 1e-6
    for _ in range(20):
        upper, fore, q = _case(exo)
        dq = RNG.normal(size=7)
        exo.set_arm_lengths_mm(upper, fore)
        mdot = (exo.mass_matrix(q + h * dq) - exo.mass_matrix(q - h * dq)) / (2 * h)
        n = mdot - 2 * exo.coriolis_matrix(q, dq)
        scale = np.abs(mdot).max() + 1e-3
        assert np.abs(n + n.T).max() < 1e-6 * scale
        x = RNG.normal(size=7)
        assert abs(x @ n @ x) < 1e-6 * scale * (x @ x)
        # and C is not trivially zero (the check would pass vacuously otherwise)
        assert np.abs(exo.coriolis_matrix(q, dq)).max() > 1e-4


def test_forward_dynamics_satisfies_eq1(exo):
    for _ in range(20):
        upper, fore, q = _case(exo)
        dq, tau = RNG.normal(size=7), RNG.normal(size=7)
        exo.set_arm_lengths_mm(upper, fore)
        out = np.zeros(7)
        ddq = exo.forward_dynamics(q, dq, tau, out=out)
        assert ddq is out
        lhs = exo.mass_matrix(q) @ ddq + exo.coriolis_matrix(q, dq) @ dq + exo.gravity(q)
        np.testing.assert_allclose(lhs, tau, atol=1e-9)


def test_arm_length_changes_dynamics_like_a_fresh_model(exo):
    """The in-place update of the locked extension joints equals a model built at those lengths."""
    for upper, fore in ((280.0, 220.0), (380.0, 300.0), (333.3, 251.7)):
        exo.set_arm_lengths_mm(upper, fore)
        fresh = ExoModel(upper, fore)
        for _ in range(5):
            q, dq = RNG.uniform(exo.q_min_rad, exo.q_max_rad), RNG.normal(size=7)
            np.testing.assert_allclose(exo.mass_matrix(q), fresh.mass_matrix(q), atol=1e-12)
            np.testing.assert_allclose(exo.gravity(q), fresh.gravity(q), atol=1e-12)
            np.testing.assert_allclose(exo.coriolis_matrix(q, dq), fresh.coriolis_matrix(q, dq), atol=1e-12)


def _simulate(exo, q0, seconds, compensate, dt=1e-3):
    """Semi-implicit Euler of eq. (1) with tau = G(q) (gravity compensation) or 0."""
    q, dq, ddq, tau = q0.copy(), np.zeros(7), np.zeros(7), np.zeros(7)
    for _ in range(int(round(seconds / dt))):
        if compensate:
            exo.update(q)
            np.copyto(tau, exo.gravity_nm)
        exo.forward_dynamics(q, dq, tau, out=ddq)
        dq += dt * ddq
        q += dt * dq
    return q, dq


def test_gravity_compensated_exo_at_rest_stays_at_rest_for_10_s(exo):
    exo.set_arm_lengths_mm(339, 256)
    q0 = exo.home_q_rad.copy()
    q, dq = _simulate(exo, q0, 10.0, compensate=True)
    assert np.abs(q - q0).max() < 1e-6  # rad, the stated drift bound
    assert np.abs(dq).max() < 1e-6


def test_uncompensated_exo_falls(exo):
    exo.set_arm_lengths_mm(339, 256)
    q0 = exo.home_q_rad.copy()
    q, _ = _simulate(exo, q0, 0.3, compensate=False)
    assert np.abs(q - q0).max() > 0.1
    # the shoulder flexion falls back towards hanging (q1 decreases), the elbow drops (q4 decreases)
    assert q[0] < q0[0] and q[3] < q0[3]
