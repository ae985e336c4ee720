"""Issue 19 item: the streamed trace.csv is written by the run's one writer process (the MCAP's), never formatted
in the loop's process, and is whole and in order at the end even when the writer process fell behind."""

import io
import json
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from exoframe.profile import load_profile
from exoframe.recording.writer import RING_BLOCKS, WRITER_NICE
from exoframe.runtime import RunOptions, build_session
from exoframe.runtime.trace import BLOCK_ROWS, CSV_FMT

DEMO = str(Path(__file__).resolve().parents[2] / "profiles/demo.toml")
RATE_HZ = 500.0


def _session(tmp_path, ticks, mcap=False, clock="sim"):
    # the template's ideal arm: the test is about the files, not the physics
    paced = {"realtime": "off", "mlock": False} if clock == "real" else {}
    return build_session(load_profile(DEMO), RunOptions(duration_s=ticks / RATE_HZ, rate_hz=RATE_HZ,
                                                        out_dir=str(tmp_path), mcap=mcap, clock=clock,
                                                        slave="example-slave", mapping="joint-copy", **paced))


def _expected_csv(trace) -> bytes:
    """The trace as numpy's own writer formats it (``%.9g``, the CSV's format): the independent reference."""
    buf = io.BytesIO()
    np.savetxt(buf, np.asarray(trace.rows()), delimiter=",", header=",".join(trace.columns), comments="",
               fmt=CSV_FMT)
    return buf.getvalue()


def _wait_drained(writer, timeout_s=30.0):
    deadline = time.monotonic() + timeout_s
    while int(writer._done[0]) < writer._put:
        assert time.monotonic() < deadline, "the resumed writer process did not drain its ring"
        time.sleep(0.01)


def test_a_stalled_writer_leaves_no_gap_in_trace_csv_or_the_mcap(tmp_path):
    """The writer process stopped for the first 140 blocks (12 more than the ring holds): meanwhile the loop's
    process writes no CSV text at all; resumed, the writer reads the 12 blocks it missed from the spill file in
    their place (later blocks came through the ring), the finished trace.csv is byte-identical to numpy's
    formatting of the rows, and the MCAP has every tick in file order."""
    block_rows = max(1, min(BLOCK_ROWS, int(RATE_HZ * 0.05)))  # the session's block (50 ms of rows)
    resume_at = (RING_BLOCKS + 12) * block_rows
    ticks = resume_at + 600
    s = _session(tmp_path, ticks, mcap=True)
    w = s.trace.writer
    assert s.trace.buffer.shape[0] == block_rows
    header = (",".join(s.trace.columns) + "\n").encode()
    seen = {}

    def before_tick(sess, i, t):  # noqa: ARG001
        if i == resume_at:
            seen["csv_while_stopped"] = (tmp_path / "trace.csv").read_bytes()
            seen["dropped"] = w.dropped_blocks
            os.kill(w.pid, signal.SIGCONT)
            _wait_drained(w)  # every later block is handed over: the missed ones are a gap in the middle

    assert w.wait_ready()  # started (its start-up overlaps the set-up), then stopped
    os.kill(w.pid, signal.SIGSTOP)
    try:
        s.run(before_tick=before_tick)
    finally:
        os.kill(w.pid, signal.SIGCONT)
    assert seen["csv_while_stopped"] == header  # the loop's process formatted nothing
    assert seen["dropped"] == resume_at // block_rows - RING_BLOCKS == w.dropped_blocks
    s.trace.close()
    assert w.csv_rows == ticks and w.csv_error is None and w.error is None
    data = (tmp_path / "trace.csv").read_bytes()
    assert data == _expected_csv(s.trace)
    t = np.loadtxt(io.BytesIO(data), delimiter=",", skiprows=1, usecols=0)
    np.testing.assert_array_equal(t, np.arange(ticks) / RATE_HZ)  # every row, in order
    with open(tmp_path / "run.mcap", "rb") as f:
        r = make_reader(f, validate_crcs=True)
        lt = [m.log_time for _, _, m in r.iter_messages(topics=["/timing"], log_time_order=False)]
        compute = [json.loads(m.data)["compute_us"] for _, _, m in r.iter_messages(topics=["/timing"],
                                                                                  log_time_order=False)]
    np.testing.assert_array_equal(lt, np.round(np.arange(ticks) * (1.0 / RATE_HZ) * 1e9).astype(np.int64))
    np.testing.assert_array_equal(np.array(compute, float), np.asarray(s.trace.column("compute_us")))


def test_a_dead_writer_process_still_gives_the_whole_trace_csv(tmp_path):
    """The writer process killed mid-run: the loop runs on, and close writes trace.csv whole from the spill."""
    ticks = 600
    s = _session(tmp_path, ticks)
    w = s.trace.writer
    s.run(before_tick=lambda sess, i, t: os.kill(w.pid, signal.SIGKILL) if i == 200 else None)
    assert s.ticks_done == ticks
    s.trace.close()
    assert w.csv_rows is None and w.error is not None  # it never reported
    assert (tmp_path / "trace.csv").read_bytes() == _expected_csv(s.trace)


def _writer_threads(pid: int, want_lowered: bool) -> tuple[list, list]:
    """The writer process's threads other than its main one, and those at WRITER_NICE under SCHED_BATCH (waiting
    up to 30 s for the worker to exist and, when ``want_lowered``, to have lowered itself: it sets its nice value,
    then its policy, so a thread seen between the two is not lowered yet)."""
    deadline = time.monotonic() + 30.0
    while True:
        workers = [t for t in os.listdir(f"/proc/{pid}/task") if int(t) != pid]
        lowered = [t for t in workers if os.getpriority(os.PRIO_PROCESS, int(t)) == WRITER_NICE
                   and os.sched_getscheduler(int(t)) == os.SCHED_BATCH]
        if (lowered if want_lowered else workers) or time.monotonic() > deadline:
            return workers, lowered
        time.sleep(0.01)


def test_the_writer_process_yields_the_cpu_to_the_loop(tmp_path):
    """Beside a paced (real-clock) loop, whose deadlines it must never take a CPU from."""
    own = os.getpriority(os.PRIO_PROCESS, 0), os.sched_getscheduler(0)
    s = _session(tmp_path, 20, clock="real")
    pid = s.trace.writer.pid
    assert s.trace.writer.wait_ready()  # its start-up overlaps the session's set-up: started, then looked at
    # the thread that serves the loop's blocks is lowered (nice and policy are per thread on Linux); the main
    # thread, which finishes the files after the loop, keeps its priority so that the end is never starved
    workers, lowered = _writer_threads(pid, want_lowered=True)
    assert lowered and WRITER_NICE == 19, workers
    assert os.sched_getscheduler(int(lowered[0])) == os.SCHED_BATCH
    assert os.getpriority(os.PRIO_PROCESS, pid) == own[0] and os.sched_getscheduler(pid) == own[1]
    assert (os.getpriority(os.PRIO_PROCESS, 0), os.sched_getscheduler(0)) == own  # the loop's is left alone
    s.run()
    s.trace.close()
    assert (tmp_path / "trace.csv").read_bytes() == _expected_csv(s.trace)


def test_beside_a_sim_clock_loop_the_writer_keeps_its_priority(tmp_path):
    """A sim-clock loop never sleeps and has no deadline: a lowered writer beside it was starved until the loop's
    end on a loaded machine (and the run's end then waited for it), so the worker keeps the normal priority."""
    own = os.getpriority(os.PRIO_PROCESS, 0), os.sched_getscheduler(0)
    s = _session(tmp_path, 20)
    pid = s.trace.writer.pid
    assert s.trace.writer.wait_ready()
    _writer_threads(pid, want_lowered=False)  # the worker exists
    time.sleep(0.2)  # a worker that lowers itself does so first thing: time to have done it
    workers = [t for t in os.listdir(f"/proc/{pid}/task") if int(t) != pid]
    assert workers and not [t for t in workers if os.getpriority(os.PRIO_PROCESS, int(t)) == WRITER_NICE]
    assert all(os.sched_getscheduler(int(t)) == own[1] for t in workers)
    s.run()
    s.trace.close()
    assert (tmp_path / "trace.csv").read_bytes() == _expected_csv(s.trace)


def _spawn_stopped(monkeypatch, resume_after_s=None):
    """Make the next writer process start stopped (SIGSTOP at spawn), resumed after ``resume_after_s`` (None:
    by the test): its start-up, which would otherwise race the session's set-up, is then late for certain."""
    import subprocess
    import threading

    import exoframe.recording.writer as writer_module

    spawned, real_popen = [], subprocess.Popen

    def popen_stopped(*args, **kwargs):
        p = real_popen(*args, **kwargs)
        os.kill(p.pid, signal.SIGSTOP)
        spawned.append(p)
        if resume_after_s is not None:
            threading.Timer(resume_after_s, os.kill, (p.pid, signal.SIGCONT)).start()
        return p

    monkeypatch.setattr(writer_module.subprocess, "Popen", popen_stopped)
    return spawned


def test_a_real_clock_loop_starts_once_the_writer_is_ready(tmp_path, monkeypatch):
    """The writer's start-up (imports, the robots' models) is over before a paced loop's first tick, so it never
    shares the machine with the first ticks: here it is held back 0.5 s past its spawn."""
    _spawn_stopped(monkeypatch, resume_after_s=0.5)
    s = _session(tmp_path, 20, mcap=True, clock="real")
    seen = {}

    def before_tick(sess, i, t):  # noqa: ARG001
        if i == 0:
            seen["ready_at_first_tick"] = sess.trace.writer._started()

    s.run(before_tick=before_tick)
    s.trace.close()
    assert seen["ready_at_first_tick"] is True
    assert s.trace.writer.error is None and s.trace.writer.csv_rows == 20


def test_a_writer_stalled_in_its_start_up_is_waited_for_at_most_the_timeout(tmp_path, monkeypatch):
    """Stopped (SIGSTOP) the moment it is spawned, so it cannot say ready: ``wait_ready(timeout_s)`` gives up
    after the timeout (False) and the writer is still there; resumed, it becomes ready and writes every row."""
    spawned = _spawn_stopped(monkeypatch)
    s = _session(tmp_path, 20, mcap=True)
    w = s.trace.writer
    assert spawned and w._proc is spawned[0]
    try:
        t0 = time.monotonic()
        ready = w.wait_ready(timeout_s=0.3)
        waited = time.monotonic() - t0
    finally:
        os.kill(w._proc.pid, signal.SIGCONT)
    assert ready is False and 0.3 <= waited < 5.0 and w._proc.poll() is None
    assert w.wait_ready() is True
    s.run()
    s.trace.close()
    assert w.error is None and w.csv_rows == 20


def test_the_writer_ends_without_teardown_unless_a_scene_pool_is_up(monkeypatch):
    """After its result the writer process exits at once (os._exit: the loop's process waits for its exit),
    but takes the normal exit while a scene model pool is still up, whose exit handlers end it."""
    import types

    from exoframe.recording import writer_process as wp

    class Exited(Exception):
        pass

    def fake_exit(code):
        raise Exited(code)

    monkeypatch.setattr(wp.os, "_exit", fake_exit)
    monkeypatch.setitem(sys.modules, "multiprocessing", types.SimpleNamespace(active_children=lambda: []))
    with pytest.raises(Exited) as fast:
        wp.exit_now(0)
    assert fast.value.args == (0,)
    monkeypatch.setitem(sys.modules, "multiprocessing", types.SimpleNamespace(active_children=lambda: ["pool"]))
    with pytest.raises(SystemExit) as normal:
        wp.exit_now(0)
    assert normal.value.code == 0
