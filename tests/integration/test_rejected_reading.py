"""A reading the sensor check rejects never feeds a torque: the safe torque uses the last accepted state."""

import numpy as np
import pytest

pytest.importorskip("pybullet")

from exoframe.profile import load_profile  # noqa: E402
from exoframe.runtime import RunOptions, build_session  # noqa: E402
from exoframe.safety import faults as F  # noqa: E402

PROFILE = "profiles/demo.toml"
ELBOW = 3


def _run_with_glitch(q_bad: float, dq_bad: float, k_glitch: int = 150, n_after: int = 5):
    """Run the demo session; at tick ``k_glitch`` the device reports an impossible elbow reading once."""
    sess = build_session(load_profile(PROFILE), RunOptions(duration_s=(k_glitch + n_after) * 0.002, record=False))
    dev = sess.master.device
    taus = []
    orig_read, orig_write = dev.read, dev.write
    tick = {"k": 0}

    def read(t, state):
        orig_read(t, state)
        if tick["k"] == k_glitch:
            state.q_rad[ELBOW] = q_bad      # e.g. a CAN error frame decoded as elbow feedback
            state.dq_rad_s[ELBOW] = dq_bad
        tick["k"] += 1

    def write(tau):
        taus.append(np.array(tau, dtype=float))
        orig_write(tau)

    dev.read, dev.write = read, write
    sess.run()
    return sess, np.array(taus), k_glitch


@pytest.mark.parametrize("q_bad, dq_bad", [(12.5, 30.0), (12.5, -30.0), (0.9, 400.0), (np.nan, np.nan)])
def test_rejected_reading_never_feeds_the_safe_torque(q_bad, dq_bad):
    sess, taus, k = _run_with_glitch(q_bad, dq_bad)
    codes = {f.code for f in sess.faults_master.faults}
    assert codes & {F.SENSOR_RANGE, F.SENSOR_VELOCITY, F.SENSOR_NONFINITE}, codes
    assert np.all(np.isfinite(taus))
    # the tick of the rejected reading and after: the safe state computed from the last accepted posture /
    # speed (gravity compensation at that posture plus damping of a slow arm), no pulse on any joint
    step = np.abs(np.diff(taus[k - 1:], axis=0)).max()
    assert step < 1.0, f"torque stepped {step:.2f} N m at the rejected reading"
    assert abs(taus[k, ELBOW] - taus[k - 1, ELBOW]) < 1.0
