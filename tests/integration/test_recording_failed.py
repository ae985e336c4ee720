"""A full disk is a fault, not a crash: every output write that fails is ``recording_failed`` naming the file
and the errno, the stations go to their safe state, the other files are still written, and the exit code is 1."""

import errno
import json
import subprocess

import pytest

pytest.importorskip("pybullet")

from exoframe.cli.main import main  # noqa: E402
from exoframe.profile import load_profile  # noqa: E402
from exoframe.runtime import RunOptions, build_session  # noqa: E402
from exoframe.safety import faults as F  # noqa: E402


@pytest.fixture
def small_fs(tmp_path):
    """A 64 KiB tmpfs (root only; skipped where mounting is not allowed)."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def test_full_disk_mid_run_is_recording_failed_and_the_safe_state(small_fs):
    s = build_session(load_profile("profiles/demo.toml"),
                      RunOptions(duration_s=0.5, rate_hz=500, out_dir=str(small_fs / "run")))
    s.run()
    f = s.faults_master.first(F.RECORDING_FAILED)
    assert f is not None and "trace spill" in f.message and "ENOSPC" in f.message
    assert f.t_s < 0.5  # during the run, not after it
    assert s.master.safe and s.slave.holding  # the loop went to its safe state and stayed there
    summary = s.write_outputs(small_fs / "run")  # nothing fits: every file named, no exception
    files = {r["file"].rsplit("/", 1)[-1] for r in summary["recording_failed"]}
    assert {"(trace spill file)", "summary.json"} <= files
    assert all(r["errno"] == errno.ENOSPC for r in summary["recording_failed"])


def test_full_disk_exit_code_and_one_line_each(small_fs, capsys):
    rc = main(["run", "--profile", "profiles/demo.toml", "--duration", "0.5", "--quiet",
               "--out", str(small_fs / "cli")])
    err = capsys.readouterr().err
    assert rc == 1
    assert "recording_failed: writing " in err and "[ENOSPC]" in err and "trace spill" in err


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    """One short recorded session whose outputs each test writes again (a write faked to fail in each)."""
    out = tmp_path_factory.mktemp("ran")
    s = build_session(load_profile("profiles/demo.toml"), RunOptions(duration_s=0.1, rate_hz=500, out_dir=str(out)))
    s.run()
    return s


@pytest.mark.parametrize("where, name", [("exoframe.runtime.report.plot_tracking", "tracking.png"),
                                         ("exoframe.runtime.report.plot_master", "master.png"),
                                         ("exoframe.runtime.report.write_report_md", "report.md"),
                                         ("exoframe.runtime.session.write_json_atomic", "summary.json")])
def test_enospc_at_each_writer_is_named_and_the_rest_written(ran, tmp_path, monkeypatch, where, name):
    from exoframe.recording.failures import RecordingFailures

    mod, fn = where.rsplit(".", 1)

    def full(path, *a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(f"{mod}.{fn}", full)
    ran.recording_failures = RecordingFailures()
    out = tmp_path / "o"
    summary = ran.write_outputs(out)  # never raises
    assert [(r["file"], r["errno"], r["errno_name"]) for r in summary["recording_failed"]] == [
        (str(out / name), errno.ENOSPC, "ENOSPC")]
    assert any(f["code"] == "recording_failed" and f"writing {out / name} failed: [ENOSPC]" in f["message"]
               for f in summary["faults"])
    if name != "summary.json":  # the rest is written, and the summary names the failure
        doc = json.loads((out / "summary.json").read_text())
        assert [r["file"] for r in doc["recording_failed"]] == [str(out / name)]
        assert (out / "trace.csv").exists()
