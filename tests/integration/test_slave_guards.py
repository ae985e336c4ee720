"""The slave station's start-in-contact and overspeed guards (issue 30): a start inside the wall never engages,
and a thrown slave faults ``slave_overspeed`` within 10 ms and holds."""

from __future__ import annotations

import numpy as np
import pytest

from exoframe.experiments import contact as C
from exoframe.experiments import faults as FX
from exoframe.profile import load_profile
from exoframe.runtime import RunOptions, build_session
from exoframe.safety import faults as F

PROFILE = "profiles/demo.toml"


def _session(slave: str, scene: dict, duration_s: float = 0.6):
    prof = load_profile(PROFILE)
    opts = RunOptions(feedback="force-reflection", feedback_config={}, master_config=dict(C.DEFAULT_MASTER),
                      scene=scene, slave=slave, slave_config=C.slave_config_for(prof, slave),
                      duration_s=duration_s, rate_hz=500.0, clock="sim")
    return build_session(prof, opts)


@pytest.mark.parametrize("slave", ["pybullet", "mujoco"])
def test_a_start_inside_the_wall_faults_and_never_engages(slave):
    pytest.importorskip(f"exoframe_{slave}")
    s = _session(slave, C.wall_scene(0.29))  # the hand starts at x = 0.307 m: 17 mm inside the wall
    peak_cmd = np.zeros(1)
    lim = np.asarray(s.slave.slave.dq_max_rad_s, float)

    def watch(sess, i, t):
        peak_cmd[0] = max(peak_cmd[0], float(np.max(np.abs(sess.slave.dq_cmd) / lim)))

    s.run(before_tick=watch)
    summ = s.summary()
    codes = [f["code"] for f in summ["faults"]]
    assert codes and codes[0] == F.START_IN_CONTACT, codes
    assert summ["latch_clearance_m"] is not None and summ["latch_clearance_m"] < -0.005
    assert (s.trace.rows()[:, s.trace.index["engaged"]] == 0).all()  # never latched
    assert peak_cmd[0] <= 1.0  # commanded joint speed within the robot's limits throughout


@pytest.mark.parametrize("slave", ["pybullet", "mujoco"])
def test_the_clearance_follows_the_table(slave):
    """Lowering the table by 10 mm raises the reported clearance by 10 mm (the hand has not moved)."""
    pytest.importorskip(f"exoframe_{slave}")
    got = []
    for top in (C.TABLE_TOP_M, C.TABLE_TOP_M - 0.01):
        s = _session(slave, C.table_scene(top_m=top), duration_s=0.002)
        got.append(s.slave.slave.clearance_m())  # the capability, at the start posture
        s.slave.shutdown()
        s.master.shutdown()
    assert 0.0 < got[0] < 0.02, got  # the fingertips ~8 mm above the table top
    assert got[1] - got[0] == pytest.approx(0.01, abs=2e-4)


def test_a_thrown_slave_faults_overspeed_within_10_ms():
    pytest.importorskip("exoframe_pybullet")
    case = next(c for c in FX.CASES if c.name == "slave ejected (overspeed)")
    row = FX.run_case(load_profile(PROFILE), case)
    assert row["outcome"] == "ok", row
    assert row["detected_after_ms"] is not None and row["detected_after_ms"] <= 10.0
    assert row["safe_after_ms"] is not None and row["safe_after_ms"] <= 10.0
