"""Issue 31: ``exoframe experiment`` and ``exoframe bench`` show a progress bar (tqdm) on a terminal's stderr,
and none with ``--json`` (stdout then holds the JSON document alone) or when stderr is not a terminal."""

import json
import os
import pty
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BENCH = ["bench", "--profile", str(ROOT / "profiles/demo.toml"), "--ticks", "200", "--paced-seconds", "0",
         "--only", "exo", "--subsystem-n", "20"]


def _run(args, tty: bool):
    """The command with stderr on a pseudo-terminal (``tty``) or a pipe; (exit code, stdout, stderr)."""
    cmd = [sys.executable, "-m", "exoframe.cli.main", *args]
    if not tty:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT)
        return p.returncode, p.stdout, p.stderr
    master, slave = pty.openpty()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=slave, cwd=ROOT, text=True)
    os.close(slave)
    err = b""
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:  # the pty's other end closed: the process is done
            break
        if not chunk:
            break
        err += chunk
    out = proc.stdout.read()
    proc.wait(600)
    os.close(master)
    return proc.returncode, out, err.decode(errors="replace")


def test_bench_shows_progress_on_a_terminal_and_none_in_json():
    code, out, err = _run(BENCH, tty=True)
    assert code == 0, err
    assert "bench: teleop tick 0/2" in err and "bench: exo 1/2" in err and "2/2" in err, err
    assert "teleop tick, back-to-back" in out  # the result itself on stdout, as before
    code, out, err = _run(BENCH + ["--json"], tty=True)
    assert code == 0, err
    assert "bench" not in err and "/2 |" not in err, err
    assert "total" in json.loads(out)  # stdout: the JSON document alone


def test_experiment_shows_progress_on_a_terminal_only(tmp_path):
    args = ["experiment", "ablation", "--duration", "0.3", "--out", str(tmp_path / "a")]
    code, out, err = _run(args, tty=True)
    assert code == 0, err
    assert "ablation: C0 0/4" in err and "ablation: C3 3/4" in err and "4/4" in err, err
    code, out, err = _run(args, tty=False)  # a pipe: no bar
    assert code == 0 and "ablation: " not in err, err
    code, out, err = _run(["experiment", "ablation", "--duration", "0.3", "--json"], tty=True)
    assert code == 0 and "ablation: " not in err, err
    assert "C3" in json.loads(out)
