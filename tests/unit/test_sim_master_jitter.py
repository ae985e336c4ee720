"""Where the simulated master's tick-to-tick hand jitter comes from (issue 30): the reading's encoder noise
through the forward kinematics, not the arm's integration, and of the size the real motors' position
quantisation gives.

The operator and the worn arm of ``experiment contact`` (dynamic mode, the de Leva hand) are driven with the
exo's gravity compensation as the only motor torque (C0 in free space), 2.4 s at 500 Hz. The hand is the exo
model's FK of the reading. Independent computations: the intended path's own second difference (the jitter
the integration may add is the excess over it), and the linear propagation of white joint noise through the
position Jacobian (a second difference of white noise has variance 6 sigma^2)."""

from __future__ import annotations

import numpy as np
import pytest

from exoframe.builtin.sim_master import SimExoMaster
from exoframe.exo.model import ExoModel
from exoframe.experiments.contact import DEFAULT_MASTER
from exoframe.kinds.master import MasterContext, MasterState
from exoframe.profile import load_profile

DT = 0.002
N = 1200
#: the AIMech motors' position feedback: 16 bits over +-12.5 rad (DAMIAO; RobStride RS03 +-12.57 rad),
#: truncated (shared/reference/can-protocols.md), rad per step
CAN_STEP_RAD = 25.0 / 65535


def _drive(**cfg):
    """(readings (N, 7), true joint angles (N, 7), intended hand points (N, 3)) of one free-space run."""
    prof = load_profile("profiles/demo.toml")
    model = ExoModel(prof.arm.upper_arm_mm, prof.arm.forearm_mm)
    dev = SimExoMaster(SimExoMaster.Config(**dict(DEFAULT_MASTER, **cfg)),
                       MasterContext(profile=prof, dt_s=DT, exo=model))
    dev.start()
    st = MasterState()
    q_read, q_true, intended = np.zeros((N, 7)), np.zeros((N, 7)), np.zeros((N, 3))
    for k in range(N):
        dev.read(k * DT, st)
        q_read[k], q_true[k], intended[k] = st.q_rad, dev.q, dev._pos
        model.update(st.q_rad)
        dev.write(model.gravity_nm)  # C0 in free space: the station's gravity compensation only
    return q_read, q_true, intended


def _fk(q):
    model = ExoModel(339.0, 256.0)
    out, jac_sq = np.zeros((len(q), 3)), np.zeros((len(q), 3))
    for k, qk in enumerate(q):
        model.update(qk)
        out[k], jac_sq[k] = model.ee_pos_m, np.sum(model.jac_p ** 2, axis=1)
    return out, jac_sq


def _d2_rms(p, start=50):
    """Per-axis RMS of the second difference p(k+1) - 2 p(k) + p(k-1), from tick ``start``, m."""
    d2 = p[2:] - 2.0 * p[1:-1] + p[:-2]
    return np.sqrt(np.mean(d2[start:] ** 2, axis=0))


@pytest.fixture(scope="module")
def runs():
    return {"quiet": _drive(noise_rad=0.0, noise_rad_s=0.0), "noisy": _drive()}


def test_the_integrated_hand_is_as_smooth_as_the_intended_path(runs):
    """Without encoder noise the hand's second difference is the intended path's to within 0.5 um per axis
    (both under 1 um): the semi-implicit Euler integration of the operator impedance adds no tick-rate jitter."""
    q_read, q_true, intended = runs["quiet"]
    np.testing.assert_array_equal(q_read, q_true)
    hand, _ = _fk(q_read)
    got, want = _d2_rms(hand), _d2_rms(intended)
    assert np.all(got < 1e-6) and np.all(want < 1e-6), (got, want)
    np.testing.assert_allclose(got, want, atol=0.5e-6)


def test_the_jitter_is_the_encoder_noise_through_the_jacobian(runs):
    """With the default noise (1e-4 rad per joint, white), the hand's jitter per axis is
    sqrt(6) sigma sqrt(mean_k sum_j J_ij(q_k)^2) to 10 %: 0.05-0.14 mm of second difference, the 123 um of the
    contact experiment's z."""
    q_read, q_true, _ = runs["noisy"]
    sigma = SimExoMaster.Config().noise_rad
    hand, _ = _fk(q_read)
    clean, jac_sq = _fk(q_true)
    got = _d2_rms(hand - clean)
    want = np.sqrt(6.0) * sigma * np.sqrt(np.mean(jac_sq[50:], axis=0))
    np.testing.assert_allclose(got, want, rtol=0.10)
    assert 40e-6 < got.min() and got.max() < 160e-6, got


def test_the_real_motors_quantisation_jitters_as_much(runs):
    """The stated sensor (the CAN frame's 16-bit position, truncated) on the same joint path gives a hand jitter
    of the same size as the simulated noise (0.5-1.5 x its norm): the jitter is a real sensor effect, which the
    command path's filter (exoframe.control.command_filter) answers, not a defect of the simulation."""
    q_read, q_true, _ = runs["noisy"]
    quantised = np.floor((q_true + 12.5) / CAN_STEP_RAD) * CAN_STEP_RAD - 12.5
    hand_q, _ = _fk(quantised)
    hand_n, _ = _fk(q_read)
    ratio = np.linalg.norm(_d2_rms(hand_q)) / np.linalg.norm(_d2_rms(hand_n))
    assert 0.5 < ratio < 1.5, ratio
    assert CAN_STEP_RAD / np.sqrt(12.0) == pytest.approx(1.1e-4, rel=0.01)  # the quantisation error's std
