"""The time-domain passivity layer's two ports (exoframe.control.passivity) against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from exoframe._kernels import passivity as K
from exoframe.control.passivity import MasterPassivity, SlavePassivity

DT = 0.002


def _drive_master(pas: MasterPassivity, torque_of, n: int, e_net_remote: float = 0.0, amp=0.3, w=2 * math.pi * 1.5):
    """q_0(t) = amp sin(w t) on joint 0; the feedback torque torque_of(q, dq) on it; returns the torques applied."""
    g = np.zeros(7)
    tau = np.zeros(7)
    dq = np.zeros(7)
    applied = np.zeros(n)
    for k in range(n):
        t = k * DT
        q, v = amp * math.sin(w * t), amp * w * math.cos(w * t)
        dq[0] = v
        tau[:] = 0.0
        tau[0] = torque_of(q, v)
        pas.apply(tau, g, dq, e_net_remote)
        applied[k] = tau[0]
    return applied


def test_a_spring_damper_feedback_absorbs_its_closed_form_energy():
    """tau = -k q - b dq against q = A sin(w t): the port takes in 1/2 k q(T)^2 + b int dq^2 dt (closed form);
    the observer (observing only) sums (tau . dq) dt, which converges to it at first order in dt."""
    k, b, amp, w = 40.0, 0.8, 0.3, 2 * math.pi * 1.5
    n = 1250  # 2.5 s
    pas = MasterPassivity(DT, enabled=False)
    _drive_master(pas, lambda q, v: -k * q - b * v, n, amp=amp, w=w)
    big_t = n * DT
    # the observer's rectangle rule samples P at the tick start: the sum over [0, T) ~ the integral over [0, T)
    q_end = amp * math.sin(w * big_t)
    int_v2 = amp ** 2 * w ** 2 * (big_t / 2 + math.sin(2 * w * big_t) / (4 * w))
    expected = 0.5 * k * q_end ** 2 + b * int_v2
    net_in = pas.energy_in_j - pas.energy_out_j
    assert net_in == pytest.approx(expected, rel=2e-2)
    assert pas.energy_out_j > 0.05  # the spring gives back what it stored: both directions are counted
    assert pas.state[K.M_SIGMA] == 1.0 and pas.state[K.M_DISS] == 0.0  # observing only: nothing scaled


def test_an_active_feedback_gets_exactly_its_budget_and_no_more():
    """tau = +b dq (negative damping, an energy source): unchecked it delivers b int dq^2 dt; with a budget
    E0 from the slave the controller lets out exactly E0, and what it removed plus E0 is the unchecked output."""
    b, amp, w, n = 0.5, 0.3, 2 * math.pi * 1.5, 1000
    free = MasterPassivity(DT, enabled=False)
    _drive_master(free, lambda q, v: b * v, n, amp=amp, w=w)
    e_free = free.energy_out_j
    t = np.arange(n) * DT
    assert e_free == pytest.approx(np.sum(b * (amp * w * np.cos(w * t)) ** 2) * DT, rel=1e-12)
    e0 = 0.25 * e_free
    pas = MasterPassivity(DT, enabled=True)
    applied = _drive_master(pas, lambda q, v: b * v, n, e_net_remote=e0, amp=amp, w=w)
    assert pas.energy_out_j == pytest.approx(e0, rel=1e-12)
    assert pas.observed_j == pytest.approx(0.0, abs=1e-12)
    assert pas.state[K.M_DISS] + e0 == pytest.approx(e_free, rel=1e-12)
    # the budget is spent by the tick where the cumulative unchecked output passes E0; the tick that crosses
    # it is scaled by the fraction left, every later output tick to zero
    p = b * (amp * w * np.cos(w * t)) ** 2
    k = int(np.searchsorted(np.cumsum(p * DT), e0))
    left = e0 - np.sum(p[:k]) * DT
    assert applied[k] == pytest.approx(b * amp * w * math.cos(w * t[k]) * left / (p[k] * DT), rel=1e-9)
    assert np.all(applied[k + 1:] == 0.0)
    assert np.all(applied[:k] == pytest.approx(b * amp * w * np.cos(w * t[:k])))


def test_a_negative_slave_net_energy_gives_no_budget():
    """The master's budget is the slave port's net energy in, floored at zero: a passive environment that took
    energy in gives the feedback none to deliver."""
    pas = MasterPassivity(DT, enabled=True)
    applied = _drive_master(pas, lambda q, v: 0.5 * v, 200, e_net_remote=-0.3)
    assert np.all(applied == 0.0) and pas.energy_out_j == 0.0


def test_gravity_is_never_scaled():
    pas = MasterPassivity(DT, enabled=True)
    g = np.linspace(1.0, 7.0, 7)
    tau = g + 2.0
    dq = np.full(7, 0.1)
    pas.apply(tau, g, dq, 0.0)
    assert np.array_equal(tau, g)


def _press(pas: SlavePassivity, n: int, v_m_s: float, f_n: float, lam: float, budget: float):
    """A reference moving at v (m/s) along -z against a force f along +z (the slave pressing in)."""
    ref = np.zeros(3)
    force = np.array([0.0, 0.0, f_n, 0.0, 0.0, 0.0])
    out = np.zeros((n, 3))
    for k in range(n):
        ref[:] = (0.0, 0.0, -v_m_s * k * DT)
        pas.apply(ref, True, force, lam, budget)
        out[k] = ref
    return out


def test_the_slave_port_pressing_in_puts_out_lambda_f_v_t():
    lam, v, f, n = 0.5, 0.03, 20.0, 400
    pas = SlavePassivity(DT, enabled=False)
    out = _press(pas, n, v, f, lam, 0.0)
    assert pas.energy_out_j == pytest.approx(lam * f * v * (n - 1) * DT, rel=1e-9)  # the first tick has no rate
    assert pas.observed_j == pytest.approx(-pas.energy_out_j)
    assert out[-1, 2] == pytest.approx(-v * (n - 1) * DT)  # observing only: the reference passes unchanged


def test_the_slave_controller_yields_by_exactly_the_excess():
    """Budget E0: the reference yields along the force once E0 is spent, so that lambda F . v_ref dt takes out
    exactly what is left; the port's output is E0 and the reference stops at the depth where E0 ran out."""
    lam, v, f, n = 0.5, 0.03, 20.0, 400
    e0 = 0.3 * lam * f * v * (n - 1) * DT
    pas = SlavePassivity(DT, enabled=True, relax_s=1.0)
    out = _press(pas, n, v, f, lam, e0)
    assert pas.energy_out_j == pytest.approx(e0, rel=1e-9)
    assert pas.observed_j == pytest.approx(0.0, abs=1e-12)
    depth = e0 / (lam * f)  # the reference's travel into the force that E0 pays for
    assert out[-1, 2] == pytest.approx(-depth, rel=1e-6)
    assert out[:, 0].max() == 0.0 and out[:, 1].max() == 0.0  # it yields along the force only


def test_the_offset_relaxes_in_free_space_with_its_time_constant():
    pas = SlavePassivity(DT, enabled=True, relax_s=0.1)
    _press(pas, 200, 0.03, 20.0, 0.5, 0.0)
    off0 = pas.state[K.S_OFF + 2]
    assert off0 > 0.0
    ref = np.zeros(3)
    free = np.zeros(6)
    for _ in range(50):
        pas.apply(ref, True, free, 0.5, 0.0)
    assert pas.state[K.S_OFF + 2] == pytest.approx(off0 * (1 - DT / 0.1) ** 50, rel=1e-12)


def test_a_nan_force_counts_as_no_force():
    pas = SlavePassivity(DT, enabled=True)
    ref = np.zeros(3)
    for k in range(10):
        ref[2] = -0.001 * k
        pas.apply(ref, True, np.full(6, np.nan), 0.5, 0.0)
    assert np.isfinite(pas.state).all() and pas.energy_out_j == 0.0
