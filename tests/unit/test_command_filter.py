"""The master's command-path pose filter (exoframe.control.command_filter) against independent computations:
scipy's lfilter of the same transfer function, the closed-form step and ramp responses, and a rotation at a
constant rate about a fixed axis for the quaternion."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import lfilter
from scipy.spatial.transform import Rotation

from exoframe.control.command_filter import CommandFilter, lag_s, stage_gain

DT = 0.002
TAU = 0.004


def _run(f: CommandFilter, pos: np.ndarray, quat: np.ndarray | None = None):
    """Feed rows of ``pos`` (n, 3) (and ``quat`` (n, 4)) through ``f``; the filtered rows."""
    out_p, out_q = np.zeros_like(pos), np.zeros((len(pos), 4))
    p, q = np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0])
    for i in range(len(pos)):
        p[:] = pos[i]
        if quat is not None:
            q[:] = quat[i]
        f.apply(p, q)
        out_p[i], out_q[i] = p, q
    return out_p, out_q


def test_the_position_is_lfilter_of_the_two_matched_pole_stages():
    """y - x0 equals scipy's lfilter of b = [a^2], a = [1, -2p, p^2] (p = 1 - a) on x - x0, from rest."""
    rng = np.random.default_rng(3)
    x = 0.3 + np.cumsum(rng.standard_normal((400, 3)) * 1e-4, axis=0)
    got, _ = _run(CommandFilter(DT, TAU), x)
    a = stage_gain(DT, TAU)
    p = 1.0 - a
    assert a == pytest.approx(1.0 - math.exp(-DT / TAU), rel=1e-15)
    want = x[0] + lfilter([a * a], [1.0, -2.0 * p, p * p], x - x[0], axis=0)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)


def test_step_response_is_the_closed_form_and_never_overshoots():
    """From x0 held, a step to x1: y(n) = x1 + (x0 - x1) p^n (1 + n a), n ticks after the step; monotone."""
    x = np.zeros((200, 3))
    x[1:] = [0.01, -0.02, 0.005]
    got, _ = _run(CommandFilter(DT, TAU), x)
    a = stage_gain(DT, TAU)
    p = 1.0 - a
    n = np.arange(200)[:, None]
    want = x[1] - x[1] * p ** n * (1.0 + n * a)
    want[0] = 0.0
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)
    assert np.all(np.diff(got[:, 0]) >= 0) and np.all(got[:, 0] <= 0.01 + 1e-15)


def test_a_ramp_lags_by_the_stated_lag():
    """A ramp at v settles at x(t - lag), lag = 2 (1 - a) / a ticks (6.17 ms at tau 4 ms, dt 2 ms); the
    continuous form's 2 tau - dt to first order."""
    v = np.array([0.05, -0.1, 0.02])  # m/s
    t = np.arange(300) * DT
    x = 0.4 + t[:, None] * v
    got, _ = _run(CommandFilter(DT, TAU), x)
    lag = lag_s(DT, TAU)
    assert lag == pytest.approx(6.17e-3, abs=0.01e-3)
    assert abs(lag - (2 * TAU - DT)) < 0.1 * DT
    np.testing.assert_allclose(got[-1], 0.4 + (t[-1] - lag) * v, rtol=0, atol=1e-12)
    assert CommandFilter(DT, TAU).lag_s == lag and CommandFilter(DT, 0.0).lag_s == 0.0


def test_white_noise_rate_is_cut_by_the_impulse_responses_difference():
    """The rate of filtered white noise (what a damper on the reference's rate sees) has the RMS
    sigma sqrt(sum (h(n) - h(n-1))^2) / dt, h(n) = a^2 (n + 1) p^n; at tau 4 ms 0.12 of the unfiltered
    sigma sqrt(2) / dt."""
    rng = np.random.default_rng(7)
    sigma = 5e-5
    x = 0.2 + sigma * rng.standard_normal((200_000, 3))
    got, _ = _run(CommandFilter(DT, TAU), x)
    a = stage_gain(DT, TAU)
    n = np.arange(400)
    h = a * a * (n + 1) * (1.0 - a) ** n
    want = sigma * math.sqrt(np.sum(np.diff(np.concatenate([[0.0], h])) ** 2)) / DT
    rate = np.diff(got[1000:], axis=0) / DT
    np.testing.assert_allclose(np.sqrt(np.mean(rate ** 2, axis=0)), want, rtol=0.02)
    assert want / (sigma * math.sqrt(2) / DT) == pytest.approx(0.122, abs=0.002)


def test_a_steady_rotation_lags_by_the_same_lag_and_stays_unit():
    """A rotation at 1 rad/s about a fixed axis: the filtered quaternion is the rotation lag earlier (to 1e-6
    rad: the nlerp of nearby quaternions), unit norm; a sign flip of the input changes nothing."""
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    w = 1.0
    t = np.arange(400) * DT
    quat = Rotation.from_rotvec(np.outer(w * t + 0.3, axis)).as_quat()
    flipped = quat.copy()
    flipped[1::2] *= -1.0  # every other sample as -q, the same rotation
    pos = np.zeros((400, 3))
    _, got = _run(CommandFilter(DT, TAU), pos, quat)
    _, got_f = _run(CommandFilter(DT, TAU), pos, flipped)
    np.testing.assert_allclose(np.linalg.norm(got, axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(got_f, got, atol=1e-15)
    want = Rotation.from_rotvec((w * (t[-1] - lag_s(DT, TAU)) + 0.3) * axis)
    err = (Rotation.from_quat(got[-1]) * want.inv()).magnitude()
    assert err < 1e-6, err


def test_off_passes_through_and_the_first_reading_primes_both_stages():
    x = np.random.default_rng(1).standard_normal((5, 3))
    got, _ = _run(CommandFilter(DT, 0.0), x)
    np.testing.assert_array_equal(got, x)
    f = CommandFilter(DT, TAU)
    got, _ = _run(f, x[:1])
    np.testing.assert_array_equal(got, x[:1])
    f.reset()
    got, _ = _run(f, x[1:2])
    np.testing.assert_array_equal(got, x[1:2])


def _session_poses(tau_s: float):
    """A 0.4 s demo session (sim-exo figure-eight, pybullet): per tick the exo model's hand pose (raw), the pose
    the master sent and the slave's mapped target position."""
    from exoframe.profile import load_profile
    from exoframe.runtime import RunOptions, build_session

    prof = load_profile("profiles/demo.toml")
    prof = prof.model_copy(update={"teleop": prof.teleop.model_copy(update={"command_filter_tau_s": tau_s})})
    s = build_session(prof, RunOptions(duration_s=0.4, clock="sim"))
    raw, sent, sent_q, raw_q = [], [], [], []

    def after(i, t):
        raw.append(s.master.exo.ee_pos_m.copy())
        raw_q.append(s.master.exo.ee_quat_xyzw.copy())
        sent.append(np.array(s.master.sample.ee_pos_m))
        sent_q.append(np.array(s.master.sample.ee_quat_xyzw))

    s.run(after_tick=after)
    rows, idx = s.trace.rows(), s.trace.index
    return (np.array(raw), np.array(raw_q), np.array(sent), np.array(sent_q),
            rows[:, idx["ee_h_x"]: idx["ee_h_x"] + 3])


def test_the_master_station_sends_the_filtered_pose_and_keeps_the_raw_one():
    """The station filters the sample's pose (tau 4 ms; the default, 0, is off) and nothing else: the exo model
    and the trace keep the raw reading; each sent pose is the filter of the raw stream, computed here apart."""
    from exoframe.profile import TeleopConfig

    assert TeleopConfig().command_filter_tau_s == 0.0  # opt-in (docs/control.md: the stability grid's numbers)
    tau = 0.004
    raw, raw_q, sent, sent_q, traced = _session_poses(tau)
    np.testing.assert_array_equal(traced, raw)
    want_p, want_q = _run(CommandFilter(DT, tau), raw, raw_q)
    np.testing.assert_allclose(sent, want_p, rtol=0, atol=1e-15)
    np.testing.assert_allclose(sent_q, want_q, rtol=0, atol=1e-15)
    # the encoder noise's tick-rate jitter is what it removes: the sent pose's second difference is a fifth
    # of the raw one's or less (closed form for white noise: 0.204 / 2.449 = 0.083)
    d2 = lambda p: np.sqrt(np.mean((p[2:] - 2 * p[1:-1] + p[:-2])[20:] ** 2))  # noqa: E731
    assert d2(sent) < 0.2 * d2(raw), (d2(sent), d2(raw))
    off_raw, _, off_sent, _, _ = _session_poses(0.0)
    np.testing.assert_array_equal(off_sent, off_raw)
