"""`exoframe run` end to end through the CLI: summary numbers, trace columns, plot, Ctrl-C."""

import csv
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from exoframe.cli.main import main

ROOT = Path(__file__).resolve().parents[2]


def test_run_writes_summary_trace_and_plot(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["run", "--profile", str(ROOT / "profiles/demo.toml"), "--duration", "3", "--rate", "500",
               "--clock", "sim", "--out", str(out), "--quiet"])
    assert rc == 0
    printed = capsys.readouterr().out
    assert f"report written to {out.resolve()}" in printed
    s = json.loads((out / "summary.json").read_text())
    assert s["ticks"] == 1500 and s["rate_hz"] == 500 and s["clock"] == "sim"
    assert s["faults"] == []
    assert s["plugins"] == {"master": "sim-exo", "slave": "pybullet", "mapping": "scaled-pose", "feedback": "none"}
    assert 0 < s["tracking_rms_m"] <= 0.002, s["tracking_rms_m"]
    assert s["tracking_max_m"] >= s["tracking_rms_m"]
    for k in ("p50", "p99", "max"):
        assert s["tick_compute_us"][k] > 0
    assert s["tick_compute_us"]["p50"] <= s["tick_compute_us"]["p99"] <= s["tick_compute_us"]["max"]
    assert s["wall_time_s"] < 3.0 * 3  # sim clock: no pacing (loose: loaded CI machines)
    # trace: one row per tick, documented columns, loadable
    with open(out / "trace.csv") as f:
        header = next(csv.reader(f))
    for col in ("t_s", "q_h_elbow_flexion", "ee_h_x", "target_x", "ee_r_x", "f_x", "tau_h_elbow_flexion", "fault"):
        assert col in header
    data = np.loadtxt(out / "trace.csv", delimiter=",", skiprows=1)
    assert data.shape == (1500, len(header))
    t = data[:, header.index("t_s")]
    assert np.allclose(np.diff(t), 0.002)
    # the recorded error agrees with the summary (an independent recomputation from the CSV)
    tgt = data[:, header.index("target_x"): header.index("target_x") + 3]
    ee = data[:, header.index("ee_r_x"): header.index("ee_r_x") + 3]
    eng = data[:, header.index("engaged")] > 0.5
    rms = np.sqrt(np.mean(np.sum((ee[eng] - tgt[eng]) ** 2, axis=1)))
    assert rms == pytest.approx(s["tracking_rms_m"], rel=1e-3)
    # the target really moves along a figure-eight of about 0.1 m width
    span = tgt[eng].max(0) - tgt[eng].min(0)
    assert 0.09 < span.max() < 0.11
    for name in ("tracking.png", "master.png"):
        png = (out / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    report = (out / "report.md").read_text()
    assert f"RMS {s['tracking_rms_m'] * 1e3:.3f} mm" in report and "![master.png](master.png)" in report


def test_bad_arguments_exit_nonzero_with_a_message(tmp_path, capsys):
    assert main(["run", "--profile", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "no such profile" in capsys.readouterr().err
    assert main(["run", "--slave", "ur5e", "--duration", "0.1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "ur5e" in err and "pybullet" in err
    assert main(["run", "--duration", "-1", "--out", str(tmp_path / "o")]) == 2
    assert main(["run", "--feedback-config", "{not json", "--duration", "0.1", "--out", str(tmp_path / "o")]) == 2
    assert "not valid JSON" in capsys.readouterr().err
    assert not (tmp_path / "o" / "summary.json").exists()


def test_ctrl_c_stops_cleanly_and_flushes(tmp_path):
    out = tmp_path / "run"
    exe = Path(sys.executable).parent / "exoframe"
    proc = subprocess.Popen([str(exe), "run", "--profile", str(ROOT / "profiles/demo.toml"), "--duration", "30",
                             "--clock", "real", "--out", str(out), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = proc.stdout.readline()  # printed once the session is built and the handlers are installed
    assert first.startswith("running demo"), first
    time.sleep(1.0)  # ~1 s of real-time ticks
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    s = json.loads((out / "summary.json").read_text())
    assert 0 < s["ticks"] < 15000  # stopped well before 30 s
    assert s["stopped_early"] == "sigint"
    assert s["estop"] == {"active": True, "source": "sigint"}
    rows = np.loadtxt(out / "trace.csv", delimiter=",", skiprows=1)
    assert rows.shape[0] == s["ticks"]
    assert "report written to" in stdout


@pytest.mark.parametrize("bad", ["-5", "nan", "inf"])
def test_run_rejects_a_bad_spin_before_anything_starts(bad, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", "--clock", "real", "--spin-us", bad, "--duration", "0.1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--spin-us must be a finite number >= 0 us" in err and bad in err
    assert not out.exists()


def test_a_busy_wait_run_paces_in_real_time(tmp_path):
    out = tmp_path / "busy"
    t0 = time.perf_counter()
    assert main(["run", "--profile", str(ROOT / "profiles/demo.toml"), "--clock", "real", "--spin-us", "2000",
                 "--duration", "0.5", "--out", str(out), "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["ticks"] == 250 and s["faults"] == [] and time.perf_counter() - t0 >= 0.5
