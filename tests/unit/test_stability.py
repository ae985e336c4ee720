"""Stability of the master PD law (eq. 17-22) on the real exoskeleton model, and of eq. (12)'s filter.

With gravity cancelled (tau = G(q) + K_p e + K_d de) and constant q_d, V = 1/2 de^T M de + 1/2 e^T K_p e
must be non-increasing along trajectories of pinocchio's forward dynamics, with dV/dt = -de^T K_d de
(eq. 19), and e -> 0 (LaSalle, eq. 20-22).
"""

import numpy as np
import pytest
from oracles.control_law import VirtualCompliance

from exoframe.control.impedance import impedance_torque
from exoframe.control.lyapunov import lyapunov_energy
from exoframe.exo.model import ExoModel
from exoframe.profile import GainsConfig

GAINS = GainsConfig()
KP = np.array(GAINS.kp_nm_per_rad)
KD = np.array(GAINS.kd_nm_s_per_rad)


@pytest.fixture(scope="module")
def exo():
    return ExoModel(339.0, 256.0)


def pd_accel(exo, q, dq, q_d):
    tau = exo.gravity(q) + KP * (q_d - q) - KD * dq  # eq. (16) with tau_ff = 0, dq_d = 0
    return exo.forward_dynamics(q, dq, tau)


def rk4(exo, q, dq, q_d, dt):
    """One RK4 step of the closed loop, with the dissipated energy int -de^T K_d de dt as a third state."""
    def f(q, dq):
        return dq, pd_accel(exo, q, dq, q_d), -dq @ (KD * dq)  # de = -dq (constant q_d)

    k1 = f(q, dq)
    k2 = f(q + 0.5 * dt * k1[0], dq + 0.5 * dt * k1[1])
    k3 = f(q + 0.5 * dt * k2[0], dq + 0.5 * dt * k2[1])
    k4 = f(q + dt * k3[0], dq + dt * k3[1])
    comb = [dt / 6 * (a + 2 * b + 2 * c + d) for a, b, c, d in zip(k1, k2, k3, k4)]
    return q + comb[0], dq + comb[1], comb[2]


def random_state(exo, rng):
    span = exo.q_max_rad - exo.q_min_rad
    q0 = exo.q_min_rad + span * rng.uniform(0.2, 0.8, 7)
    dq0 = rng.normal(0.0, 0.5, 7)
    return q0, dq0


def check_trajectory(exo, seed, t_end=5.0, dt=1e-3):
    rng = np.random.default_rng(seed)
    q, dq = random_state(exo, rng)
    q_d = exo.home_q_rad.copy()
    energy = lambda q, dq: lyapunov_energy(exo.mass_matrix(q), q_d - q, -dq, KP)  # noqa: E731
    v0 = v_prev = energy(q, dq)
    e0 = np.linalg.norm(q_d - q)
    dissipated = 0.0
    for _ in range(int(t_end / dt)):
        q, dq, dw = rk4(exo, q, dq, q_d, dt)
        dissipated += dw
        v = energy(q, dq)
        assert v <= v_prev + 1e-9 * v0, "V increased along the trajectory"
        # eq. (19): V(t) - V(0) equals the integral of -de^T K_d de along the trajectory
        assert v - v0 == pytest.approx(dissipated, rel=2e-3, abs=1e-4 * v0)
        v_prev = v
    assert v < 1e-4 * v0
    assert np.linalg.norm(q_d - q) < 0.01 * e0
    return v0, v


@pytest.mark.parametrize("seed", [0, 1])
def test_lyapunov_non_increasing_and_error_converges(exo, seed):
    check_trajectory(exo, seed)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(2, 22))
def test_lyapunov_many_initial_states(exo, seed):
    check_trajectory(exo, seed)


def test_without_damping_energy_is_conserved_so_the_check_can_fail(exo):
    """Control: K_d = 0 makes dV/dt = 0 (eq. 19): V stays, e does not converge — the convergence
    assertions above are not vacuous."""
    rng = np.random.default_rng(5)
    q, dq = random_state(exo, rng)
    q_d = exo.home_q_rad.copy()
    v0 = lyapunov_energy(exo.mass_matrix(q), q_d - q, -dq, KP)
    dt = 5e-4
    for _ in range(1000):
        a = lambda q, dq: exo.forward_dynamics(q, dq, exo.gravity(q) + KP * (q_d - q))  # noqa: E731
        k1q, k1v = dq, a(q, dq)
        k2q, k2v = dq + 0.5 * dt * k1v, a(q + 0.5 * dt * k1q, dq + 0.5 * dt * k1v)
        k3q, k3v = dq + 0.5 * dt * k2v, a(q + 0.5 * dt * k2q, dq + 0.5 * dt * k2v)
        k4q, k4v = dq + dt * k3v, a(q + dt * k3q, dq + dt * k3v)
        q = q + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        dq = dq + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    v = lyapunov_energy(exo.mass_matrix(q), q_d - q, -dq, KP)
    assert v == pytest.approx(v0, rel=1e-4)


def test_sampled_control_loop_converges(exo):
    """The real control code (impedance_torque at a 1 kHz tick, torque held) drives e -> 0 too."""
    rng = np.random.default_rng(9)
    q, dq = random_state(exo, rng)
    q_d, zero = exo.home_q_rad.copy(), np.zeros(7)
    tau = np.zeros(7)
    e0 = np.linalg.norm(q_d - q)
    h = 5e-4
    for _ in range(5000):  # 5 s
        exo.update(q)
        impedance_torque(exo.gravity_nm, KP, KD, q_d, q, zero, dq, zero, tau)
        for _ in range(2):  # semi-implicit Euler substeps, torque held over the tick
            dq = dq + h * exo.forward_dynamics(q, dq, tau)
            q = q + h * dq
    assert np.linalg.norm(q_d - q) < 0.01 * e0
    assert np.linalg.norm(dq) < 0.05  # rad/s; the slow shoulder mode decays at ~1.4 /s


@pytest.mark.parametrize("method", ["zoh", "backward-euler"])
def test_virtual_compliance_energy_decays_for_random_spd_parameters(method):
    """Eq. (12) with no input: E = 1/2 v^T M_a v + 1/2 p^T K_a p never grows from tick to tick."""
    rng = np.random.default_rng(11)
    for _ in range(40):
        mats = []
        for _ in range(3):
            q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
            mats.append(q @ np.diag(np.exp(rng.uniform(-3, 6, 3))) @ q.T)
        m, c, k = mats
        dt = float(np.exp(rng.uniform(np.log(1e-4), np.log(0.05))))
        vc = VirtualCompliance(m, c, k, dt, delta_p_max_m=1e9, method=method)
        vc.x[:] = list(rng.normal(size=6))
        x = np.array(vc.x)
        e_prev = 0.5 * x[3:] @ m @ x[3:] + 0.5 * x[:3] @ k @ x[:3]
        for _ in range(200):
            vc.step3(0.0, 0.0, 0.0)
            x = np.array(vc.x)
            e = 0.5 * x[3:] @ m @ x[3:] + 0.5 * x[:3] @ k @ x[:3]
            assert e <= e_prev * (1 + 1e-9) + 1e-300
            e_prev = e
