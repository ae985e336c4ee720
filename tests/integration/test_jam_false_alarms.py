"""False alarms of the master jam detector (its 10 ms still-joint timer), with torque sensing and the stated noise.

The simulated exoskeleton is given the torque sensing the AIMech has, as the fault experiment's jam row does: its
joint torque reads what the motors were asked plus Gaussian noise of ``TORQUE_NOISE_FRACTION`` of each joint's
torque bound (the noise the thresholds are set against). Over a full figure-eight (the joints pass through their
turning points, where they stand still) and over fuzzed sessions (random non-finite and out-of-range values in
every plugin output and link record, tests/integration/test_fuzz_session.py's fuzzer), no jam may be raised.
"""

import math

import numpy as np
import pytest

pytest.importorskip("pybullet")

from test_fuzz_session import RATE_HZ, Fuzzer  # noqa: E402 - the fuzz property test's corruption, same directory

from exoframe.profile import load_profile  # noqa: E402
from exoframe.runtime import RunOptions, build_session  # noqa: E402
from exoframe.safety import faults as F  # noqa: E402
from exoframe.safety.jam import TORQUE_NOISE_FRACTION  # noqa: E402

PROFILE = "profiles/demo.toml"
JAM_CODES = {F.JAM_STALL, F.JAM_TORQUE_MISMATCH}
#: fuzzed sessions x ticks for the false-alarm count (the full 10^5-tick property test runs without torque sensing)
FUZZ_SESSIONS, FUZZ_TICKS = 2, 2500


@pytest.fixture(scope="module")
def profile():
    return load_profile(PROFILE)


def _sense_torque_with_noise(sess, rng) -> dict:
    """Torque sensing on the master: the reading is the last command plus the stated noise; counts what the jam
    detector saw (ticks evaluated, ticks with a still joint)."""
    m = sess.master
    sigma = TORQUE_NOISE_FRACTION * np.asarray(m.envelope.tau_max_nm, dtype=float)
    seen = {"evaluated": 0, "still": 0}
    read, update = m.device.read, m.jam.update
    still = math.radians(sess.profile.safety.jam.still_speed_deg_s)

    def noisy_read(t, state):
        read(t, state)
        state.tau_measured_nm[:] += rng.normal(0.0, sigma)

    def counting_update(t, q, dq, *rest):
        seen["evaluated"] += 1
        seen["still"] += bool(np.any(np.abs(dq) < still))
        return update(t, q, dq, *rest)

    m.device.read = noisy_read
    m.jam.update = counting_update
    m.senses_torque = True
    return seen


def _jams(sess) -> list:
    return [f for f in sess.faults_master.to_list() if f["code"] in JAM_CODES]


def test_no_jam_over_a_full_figure_eight_with_torque_noise(profile):
    sess = build_session(profile, RunOptions(duration_s=0.01, rate_hz=RATE_HZ, record=False))
    cfg = sess.master.device.config
    duration = cfg.ramp_s + 1.0 / cfg.freq_hz + 0.2  # the ramp, one whole figure-eight and a margin
    sess = build_session(profile, RunOptions(duration_s=duration, rate_hz=RATE_HZ, record=False))
    seen = _sense_torque_with_noise(sess, np.random.default_rng(17))
    sess.run()
    assert _jams(sess) == []
    assert not sess.faults_master.active
    # the detector ran on every tick, and the joints did stand still (the fast timer's condition) on many of them
    assert seen["evaluated"] >= sess.ticks_done - 1
    assert seen["still"] > 100, seen


def test_no_jam_in_fuzzed_sessions_with_torque_sensing(profile):
    rng = np.random.default_rng(20261218)
    ticks = injections = 0
    jams = []
    for _ in range(FUZZ_SESSIONS):
        sess = build_session(profile, RunOptions(duration_s=FUZZ_TICKS / RATE_HZ, rate_hz=RATE_HZ, record=False))
        seen = _sense_torque_with_noise(sess, np.random.default_rng(rng.integers(1 << 63)))
        fz = Fuzzer(sess, np.random.default_rng(rng.integers(1 << 63)))  # corrupts the noisy reading too
        sess.run(before_tick=fz.before_tick)
        ticks += sess.ticks_done
        injections += fz.injections
        jams += _jams(sess)
        assert seen["evaluated"] > FUZZ_TICKS // 2  # mostly running, not sitting in a fault
    assert jams == [], jams[:3]
    assert ticks >= FUZZ_SESSIONS * FUZZ_TICKS and injections >= 10
