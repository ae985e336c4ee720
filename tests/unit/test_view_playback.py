"""The playback index of ``exoframe view FILE.mcap``: session time -> recorded tick -> view frame (no browser)."""

import math
from pathlib import Path

import numpy as np
import pytest

from exoframe.profile import load_profile
from exoframe.recording.reader import Recording
from exoframe.runtime import RunOptions, build_session
from exoframe.runtime.trace import trace_columns
from exoframe.view.frame import ViewFrame
from exoframe.view.playback import FaultRecord, RecordedRun

ROOT = Path(__file__).resolve().parents[2]
RATE_HZ = 500.0
DT_S = 1.0 / RATE_HZ


def _synthetic(n: int = 100, faults=(), arms=((-math.inf, 339.0, 256.0),), compute_us=None, late_us=None):
    """A run of ``n`` ticks at t = (i + 1) dt whose joint angles encode the tick index (q = i * 1e-3 rad)."""
    t = (np.arange(n) + 1) * DT_S
    q = np.arange(n)[:, None] * 1e-3
    pose = np.tile([0.4, 0.0, 0.5, 0.0, 0.0, 0.0, 1.0], (n, 1))
    return RecordedRun(t, np.repeat(q, 7, axis=1), np.repeat(q, 7, axis=1), pose, pose, np.zeros((n, 6)),
                       np.zeros(n), np.ones(n), np.full(n, 100.0) if compute_us is None else compute_us,
                       np.zeros(n) if late_us is None else late_us, RATE_HZ, arms, faults)


def test_index_at_is_the_last_tick_at_or_before_the_time():
    run = _synthetic()
    for k in (0, 1, 37, 99):
        t_k = (k + 1) * DT_S
        assert run.index_at(t_k) == k  # exactly at a tick: that tick
        assert run.index_at(t_k + 0.5 * DT_S) == k  # between ticks: the earlier one
    assert run.index_at(0.0) == 0 and run.index_at(-5.0) == 0  # before the first tick: the first
    assert run.index_at(10.0) == 99  # after the end: the last
    with pytest.raises(ValueError, match="finite"):
        run.index_at(math.nan)


def test_fill_copies_the_tick_and_the_arm_lengths_and_faults_in_force():
    faults = (FaultRecord(0.05, "master:estop:view", "estop: e-stop (view)", False),
              FaultRecord(0.07, "master:operator", "reset: cleared", True),
              FaultRecord(0.15, "slave:watchdog", "stale: no sample", False))
    arms = ((-math.inf, 339.0, 256.0), (0.08, 350.0, 260.0))
    late = np.zeros(100)
    late[[10, 20, 30]] = 2000.0  # three ticks start a whole period late: deadline misses
    run = _synthetic(faults=faults, arms=arms, late_us=late)
    f = ViewFrame(run.n_slave_joints)
    run.fill(f, run.index_at(0.03))
    assert f.t_s == pytest.approx(15 * DT_S) and np.allclose(f.q_r_rad, 14e-3) and np.allclose(f.q_h_rad, 14e-3)
    assert tuple(f.arm_lengths_mm) == (339.0, 256.0) and not f.estop_active and f.fault_lines == ()
    assert (f.deadline_misses, f.ticks, f.tick_compute_us) == (1, 15, 100.0)
    run.fill(f, run.index_at(0.06))
    assert f.estop_active and f.estop_source == "view" and f.fault_lines == ("master:estop:view estop",)
    run.fill(f, run.index_at(0.09))
    assert tuple(f.arm_lengths_mm) == (350.0, 260.0) and not f.estop_active  # the reset cleared it
    run.fill(f, run.index_at(0.2))
    assert f.fault_lines == ("slave:watchdog stale",) and f.deadline_misses == 3


def test_bad_runs_are_refused_by_name():
    with pytest.raises(ValueError, match="no ticks"):
        _synthetic(n=0)
    with pytest.raises(ValueError, match="not increasing"):
        RecordedRun([0.0, 0.0], *([np.zeros((2, 7))] * 4), np.zeros((2, 6)), *([np.zeros(2)] * 4), RATE_HZ,
                    [(0.0, 339.0, 256.0)])


def test_a_real_recording_plays_back_the_ticks_the_loop_recorded(tmp_path):
    """A 0.4 s sim-clock demo run: the frame at any time is the loop's own trace row of that tick."""
    s = build_session(load_profile(str(ROOT / "profiles/demo.toml")),
                      RunOptions(duration_s=0.4, rate_hz=RATE_HZ, out_dir=str(tmp_path), scene={"preset": "wall"}))
    s.run()
    rows = np.array(s.trace.rows())
    s.trace.close()
    run = RecordedRun.from_recording(Recording(tmp_path / "run.mcap"))
    assert run.n == rows.shape[0] == 200
    cols = trace_columns(s.master.exo.joint_names, s.slave.slave.joint_names)
    ix = {c: i for i, c in enumerate(cols)}
    q_r = [ix[f"q_r_{n}"] for n in s.slave.slave.joint_names]
    q_h = [ix[f"q_h_{n}"] for n in s.master.exo.joint_names]
    f = ViewFrame(run.n_slave_joints)
    for t in (0.0, 0.1003, 0.25, 0.4, 9.0):
        k = int(np.searchsorted(rows[:, 0], t, side="right")) - 1  # the loop's own times
        k = min(max(k, 0), rows.shape[0] - 1)
        run.fill(f, run.index_at(t))
        assert f.t_s == rows[k, 0]
        np.testing.assert_array_equal(f.q_r_rad, rows[k, q_r])
        np.testing.assert_array_equal(f.q_h_rad, rows[k, q_h])
        np.testing.assert_array_equal(f.ee_r_pos_m, rows[k, ix["ee_r_x"]: ix["ee_r_x"] + 3])
        np.testing.assert_array_equal(f.target_pos_m, rows[k, ix["target_x"]: ix["target_x"] + 3])
        assert tuple(f.arm_lengths_mm) == (339.0, 256.0)  # the demo profile's, no live change
    # the slave moved during the run: the playback shows different postures at different times
    run.fill(f, 0)
    q0 = f.q_r_rad.copy()
    run.fill(f, run.n - 1)
    assert np.max(np.abs(f.q_r_rad - q0)) > 1e-3


def test_exoframe_view_refuses_a_bad_file_in_one_line_naming_it(tmp_path, capsys):
    from exoframe.cli.main import main

    bad = tmp_path / "notes.mcap"
    bad.write_text("not a recording\n")
    for path in (bad, tmp_path / "missing.mcap"):
        assert main(["view", str(path), "--port", "0"]) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and str(path) in err and err.startswith("error: "), err
