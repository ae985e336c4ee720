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


def _rotation(rpy):
    cr, sr, cp, sp, cy, sy = (f(a) for a in rpy for f in (math.cos, math.sin))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _unit(x):
    return x / np.linalg.norm(x)


def test_the_bounce_governor_offsets_the_reference_by_the_excess_approach_speed():
    """The bounce governor against an independent computation: with a budget large enough that the admittance
    never acts, the reference the port sends is the received one plus -tau_d min(v_m . n + v_out, 0) n in the
    flight after a contact (for bounce_window_s), and exactly the received one otherwise. v_m is the slave
    end-effector's finite-difference velocity taken into the master frame (R_ms^T v_s / s); n is re-estimated in
    contact: F less its component along v_m when the slave slides (more than 45 deg between F and v_m's line),
    else kept (a contact's first tick: F's direction); v_out = max(v_m . n, 0) on the contact's first free tick."""
    tau, window, s = 0.05, 0.031, 1.5
    r_ms = _rotation((0.3, -0.2, 1.1))
    pas = SlavePassivity(DT, enabled=True, bounce_damping_s=tau, bounce_window_s=window)
    ee = np.zeros(3)
    pas.attach_slave(ee, r_ms, s)
    f_dir = _unit(np.array([0.2, -0.5, 1.0]))
    rng = np.random.default_rng(3)
    n_ticks, touch, release = 70, 10, 25
    ee_path = np.cumsum(rng.normal(0.0, 1e-4, (n_ticks, 3)), axis=0)  # ~0.05 m/s, every direction
    ref = np.zeros(3)
    got = np.zeros((n_ticks, 3))
    want = np.zeros((n_ticks, 3))
    normal, t_free, slides, v_out = None, None, 0, 0.0
    for k in range(n_ticks):
        ee[:] = ee_path[k]  # read in place, as the station's state array
        in_contact = touch <= k < release
        force = np.r_[12.0 * f_dir if in_contact else np.zeros(3), np.zeros(3)]
        ref[:] = (0.01 * k, 0.0, -0.002 * k)
        raw = ref.copy()
        pas.apply(ref, True, force, 0.5, 1e9)
        got[k] = ref - raw
        v_m = r_ms.T @ ((ee_path[k] - ee_path[k - 1]) / DT) / s if k > 0 else np.zeros(3)
        if in_contact:
            e = _unit(force[:3])
            c = e @ _unit(v_m)
            if c * c < 0.5:
                normal = _unit(e - c * _unit(v_m))
                slides += 1
            elif t_free != 0.0 and (normal is None or e @ normal < math.sqrt(0.5)):
                normal = e
            t_free = 0.0
        elif t_free is not None:
            if t_free == 0.0:
                v_out = max(v_m @ normal, 0.0)
            t_free += DT
            if t_free <= window + 1e-12:
                want[k] = -tau * min(v_m @ normal + v_out, 0.0) * normal
    assert 0 < slides < release - touch  # both branches of the normal's estimate are exercised
    assert np.abs(pas.state[K.S_OFF:K.S_OFF + 3]).max() == 0.0  # the admittance never acted
    assert np.abs(got[:release]).max() == 0.0  # off before the first contact and in contact
    assert np.count_nonzero(np.abs(want[release:]).max(axis=1)) >= 3  # the case exercises the term
    assert np.count_nonzero(np.abs(want[release:]).max(axis=1) == 0.0) >= 3  # and its zero side
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-15)
    assert np.abs(got[release + round(window / DT) + 1:]).max() == 0.0  # off after its window


def test_the_bounce_governors_normal_and_excess_in_closed_form():
    """Closed form: a slave sliding at 0.1 m/s along t on a surface of normal n, pressed with F = F_n (n - mu t)
    (Coulomb friction, mu = 0.5: the force 27 deg off the normal), gives the normal n exactly. It leaves at
    v_out = 0.03 m/s along n; in the flight, an approach at w = 0.05 m/s gives +tau (w - v_out) n, and one at
    0.02 m/s (slower than it left) nothing."""
    tau, f_n, mu, v_out = 0.05, 15.0, 0.5, 0.03
    n = _unit(np.array([0.1, 0.2, 1.0]))
    t = _unit(np.cross(n, [1.0, 0.0, 0.0]))
    pas = SlavePassivity(DT, enabled=True, bounce_damping_s=tau)
    ee = np.zeros(3)
    pas.attach_slave(ee, np.eye(3), 1.0)
    force = np.r_[f_n * (n - mu * t), np.zeros(3)]
    free = np.zeros(6)
    ref = np.zeros(3)
    for k in range(20):
        ee[:] = 0.1 * k * DT * t
        ref[:] = 0.0
        pas.apply(ref, True, force, 0.5, 1e9)
        assert np.abs(ref).max() == 0.0  # never in contact
    np.testing.assert_allclose(pas.state[K.S_N:K.S_N + 3], n, atol=1e-12)
    for w, want in ((-v_out, 0.0), (0.05, tau * (0.05 - v_out)), (0.02, 0.0)):
        ee[:] -= w * DT * n  # one tick along -w n: w > 0 approaches the surface
        ref[:] = 0.0
        pas.apply(ref, True, free, 0.5, 1e9)
        np.testing.assert_allclose(ref, want * n, atol=1e-12)
    assert pas.state[K.S_VOUT] == pytest.approx(v_out, rel=1e-9)


def test_the_bounce_governor_is_off_without_a_force_path_or_with_the_layer_off():
    """C0 (lambda 0: no force path) and ``--passivity off`` leave the reference exactly as received."""
    for lam, enabled in ((0.0, True), (0.5, False)):
        pas = SlavePassivity(DT, enabled=enabled, bounce_damping_s=0.05)
        ee = np.zeros(3)
        pas.attach_slave(ee, np.eye(3), 1.0)
        ref = np.zeros(3)
        for k in range(40):
            ee[2] = 0.001 * math.sin(0.3 * k)
            ref[:] = (0.0, 0.0, -0.001 * k)
            raw = ref.copy()
            pas.apply(ref, True, np.array([0.0, 0.0, 10.0 if k < 10 else 0.0, 0, 0, 0]), lam, 1e9)
            assert np.array_equal(ref, raw), (lam, enabled, k)
