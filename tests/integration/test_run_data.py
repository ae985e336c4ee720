"""Issue 16 items 7-9: run data survives bad output dirs and kills, JSON is atomic and NaN-free, CLI bounds."""

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from killed_runs import kill, start_run, ticked_s

import exoframe.runtime
from exoframe.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
DEMO = str(ROOT / "profiles/demo.toml")


def _run(args, capsys):
    rc = main(["run", "--profile", DEMO, "--quiet", *args])
    return rc, capsys.readouterr()


# item 7: a bad --out fails before any plugin starts, in one line ------------------------------------------
@pytest.fixture
def no_session(monkeypatch):
    """Fail the test if a session (and so any plugin) is built."""
    def refuse(*a, **k):
        raise AssertionError("a session was built before --out was checked")

    monkeypatch.setattr(exoframe.runtime, "build_session", refuse)


@pytest.mark.parametrize("kind", ["under_a_file", "dev_null", "existing_file"])
def test_bad_out_is_one_line_before_any_plugin(tmp_path, capsys, no_session, kind):
    f = tmp_path / "file"
    f.write_text("x")
    out = {"under_a_file": f / "sub", "dev_null": Path("/dev/null/x"), "existing_file": f}[kind]
    rc, cap = _run(["--duration", "0.1", "--out", str(out)], capsys)
    assert rc == 2
    err = cap.err.strip()
    assert err.count("\n") == 0 and err.startswith("error: ") and "--out" in err and str(out) in err, err
    assert "Traceback" not in cap.err


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root can write into a 0500 dir")
def test_unwritable_out_is_refused(tmp_path, capsys, no_session):
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    try:
        rc, cap = _run(["--duration", "0.1", "--out", str(d / "run")], capsys)
    finally:
        d.chmod(0o700)
    assert rc == 2 and "--out" in cap.err and cap.err.strip().count("\n") == 0


def test_oserror_anywhere_in_the_cli_is_one_line(tmp_path, capsys, monkeypatch):
    def boom(*a, **k):
        raise PermissionError(13, "Permission denied", str(tmp_path / "x"))

    monkeypatch.setattr("exoframe.profile.load_profile", boom)
    rc, cap = _run(["--out", str(tmp_path / "run")], capsys)
    err = cap.err.strip()
    assert rc == 2 and err.count("\n") == 0 and "Permission denied" in err and str(tmp_path / "x") in err, err


# item 8: the trace streams to disk; outputs are atomic, never mixed, never NaN ---------------------------
def test_sigkilled_run_leaves_a_readable_trace_prefix_and_no_stale_files(tmp_path):
    pandas = pytest.importorskip("pandas")
    out = tmp_path / "run"
    out.mkdir()
    for name in ("summary.json", "report.md", "tracking.png", "master.png"):  # a previous run's files
        (out / name).write_text("old run")
    (out / "notes.txt").write_text("the user's own file")
    proc = start_run(out, tmp_path)
    try:
        ticked_s(out / "trace.csv", 0.5, timeout_s=120.0)  # rows on disk, however busy the machine
    finally:
        kill(proc)
    df = pandas.read_csv(out / "trace.csv")
    assert len(df) > 0 and {"t_s", "fault", "ee_r_x"} <= set(df.columns)
    assert np.isfinite(df["t_s"].to_numpy()).all() and df["t_s"].is_monotonic_increasing
    assert not df.isna().all(axis=1).any()  # whole rows only
    for name in ("summary.json", "report.md", "tracking.png", "master.png"):
        assert not (out / name).exists(), f"{name} of the previous run left beside this run's trace"
    assert (out / "notes.txt").read_text() == "the user's own file"


def test_trace_memory_is_bounded_and_the_stream_matches_the_metrics(tmp_path):
    from exoframe.profile import load_profile
    from exoframe.runtime import RunOptions, build_session

    out = tmp_path / "run"
    # a day at 500 Hz: the in-memory part does not grow with the run's length
    s = build_session(load_profile(DEMO), RunOptions(duration_s=86_400.0, out_dir=str(out)))
    assert s.trace.buffer.nbytes < 1_000_000
    assert s.loop.world_us.nbytes + s.loop.stats.compute_us.nbytes + s.loop.stats.late_us.nbytes < 30_000_000
    s.run(before_tick=lambda sess, i, t: sess.request_stop("test") if i == 1000 else None)
    summary = s.write_outputs(out)
    data = np.loadtxt(out / "trace.csv", delimiter=",", skiprows=1)
    assert data.shape[0] == 1001 == s.trace.n == summary["ticks"]
    assert np.allclose(data, s.trace.rows(), rtol=1e-8, atol=1e-12, equal_nan=True)
    assert summary["tracking_rms_m"] > 0 and (out / "tracking.png").exists()
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]  # no spill or temp files left


def test_summary_and_report_are_written_atomically(tmp_path, capsys, monkeypatch):
    replaced = []
    real = os.replace

    def spy(src, dst, *a, **k):
        replaced.append((Path(src), Path(dst)))
        return real(src, dst, *a, **k)

    monkeypatch.setattr(os, "replace", spy)
    out = tmp_path / "run"
    rc, _ = _run(["--duration", "0.2", "--out", str(out)], capsys)
    assert rc == 0
    dsts = {d.name: s for s, d in replaced}
    assert {"summary.json", "report.md"} <= set(dsts)
    for name in ("summary.json", "report.md"):
        assert dsts[name].parent == out  # the temp file lives in the same directory


def test_atomic_json_never_leaves_a_partial_file_and_has_no_bare_nan(tmp_path, monkeypatch):
    from exoframe.runtime.outputs import write_json_atomic

    p = tmp_path / "summary.json"
    write_json_atomic(p, {"a": float("nan"), "b": [1.0, float("inf"), np.float64("nan")], "c": np.int64(3)})
    text = p.read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"a": None, "b": [1.0, None, None], "c": 3}

    def fail(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError):
        write_json_atomic(p, {"a": 2})
    assert json.loads(p.read_text())["c"] == 3  # the old file is intact
    assert sorted(x.name for x in tmp_path.iterdir()) == ["summary.json"]  # no temp file left


def test_networked_summary_has_no_bare_nan(tmp_path):
    from exoframe.runtime.networked import write_station_summary

    write_station_summary(tmp_path, {"role": "slave", "tracking_rms_m": float("nan"),
                                     "link": {"age_ms": np.float64("nan")}})
    text = (tmp_path / "summary.json").read_text()
    assert "NaN" not in text
    assert json.loads(text)["link"] == {"age_ms": None}


def test_experiment_json_is_written_atomically(tmp_path, capsys, monkeypatch):
    replaced = []
    real = os.replace
    monkeypatch.setattr(os, "replace", lambda src, dst, *a, **k: (replaced.append(Path(dst)), real(src, dst))[1])
    out = tmp_path / "gravity"
    rc = main(["experiment", "gravity", "--profile", DEMO, "--out", str(out), "--duration", "0.5", "--rate", "50"])
    assert rc == 0
    assert out / "gravity.json" in replaced
    assert "NaN" not in (out / "gravity.json").read_text()


# item 9: CLI bounds and plugins that fail to come up -------------------------------------------------------
@pytest.mark.parametrize("args, needle", [
    (["--duration", "inf"], "--duration"),
    (["--duration", "1e6"], "--duration"),
    (["--duration", "1e-9"], "--duration"),
    (["--duration", "nan"], "--duration"),
    (["--link-delay-ticks", "-5"], "--link-delay-ticks"),
    (["--link-delay-ticks", "10001"], "--link-delay-ticks"),
    (["--link-delay-ticks", "100000000"], "--link-delay-ticks"),
])
def test_cli_bounds_name_the_allowed_range(tmp_path, capsys, no_session, args, needle):
    rc, cap = _run([*args, "--out", str(tmp_path / "run")], capsys)
    assert rc == 2
    err = cap.err.strip()
    assert err.count("\n") == 0 and needle in err and "allowed" in err, err


def test_help_states_the_ranges(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "24 h" in text and "0..10000" in text


class _Calls:
    closed: list = []


def _failing(kind_cls, where):
    class Failing(kind_cls):
        def __init__(self, *a, **k):
            if where == "init":
                raise RuntimeError("boom in init")
            super().__init__(*a, **k)

        def start(self):
            if where == "start":
                raise RuntimeError("boom in start")
            return super().start()

        def close(self):
            _Calls.closed.append(self.plugin_name)
            return super().close()

    Failing.plugin_name = kind_cls.plugin_name
    return Failing


@pytest.mark.parametrize("kind, where", [("slaves", "init"), ("slaves", "start"), ("masters", "init"),
                                         ("masters", "start")])
def test_plugin_that_fails_to_come_up_is_one_line_and_the_others_are_stopped(tmp_path, capsys, monkeypatch,
                                                                              kind, where):
    from exoframe import registry

    real = registry.load_plugin
    _Calls.closed = []

    def load(k, name):
        cls = real(k, name)
        return _failing(cls, where) if k == kind else (_failing(cls, "never") if k in ("slaves", "masters")
                                                       else cls)

    monkeypatch.setattr(registry, "load_plugin", load)
    out = tmp_path / "run"
    rc, cap = _run(["--duration", "0.2", "--out", str(out)], capsys)
    assert rc == 2
    err = cap.err.strip()
    assert err.count("\n") == 0 and "Traceback" not in cap.err, cap.err
    name = "pybullet" if kind == "slaves" else "sim-exo"
    assert name in err and f"boom in {where}" in err and "RuntimeError" in err
    if kind == "masters":
        assert "pybullet" in _Calls.closed  # the slave robot that was already started is stopped
    if where == "start":
        assert name in _Calls.closed
    assert not (out / "summary.json").exists()


def test_debug_shows_the_traceback(tmp_path, capsys, monkeypatch):
    from exoframe import registry

    real = registry.load_plugin
    monkeypatch.setattr(registry, "load_plugin",
                        lambda k, n: _failing(real(k, n), "start") if k == "slaves" else real(k, n))
    rc = main(["--debug", "run", "--profile", DEMO, "--quiet", "--duration", "0.2", "--out", str(tmp_path / "r")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and "boom in start" in err


def test_duration_of_exactly_one_tick_runs(tmp_path, capsys):
    rc, _ = _run(["--duration", str(1 / 500), "--out", str(tmp_path / "run")], capsys)
    assert rc == 0
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["ticks"] == 1
    assert math.isfinite(json.loads((tmp_path / "run" / "summary.json").read_text())["wall_time_s"])
