"""A real-clock ``exoframe run`` in its own process, killed with SIGKILL once it has ticked (the killed-run
tests of the trace, the recording and its recovery share it)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

DEMO = str(Path(__file__).resolve().parents[2] / "profiles/demo.toml")


def start_run(out: Path, cwd: Path, duration_s: float = 60.0) -> subprocess.Popen:
    """Start the demo profile on the real clock into ``out``; returns once it printed "running ..." (the
    session is built and about to tick)."""
    proc = subprocess.Popen([sys.executable, "-m", "exoframe.cli.main", "run", "--profile", DEMO, "--duration",
                             f"{duration_s:g}", "--clock", "real", "--out", str(out), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=cwd)
    line = proc.stdout.readline()
    if not line.startswith("running"):
        kill(proc)
        raise AssertionError((line, proc.stderr.read()))
    return proc


def ticked_s(trace_csv: Path, until_s: float, timeout_s: float) -> float:
    """Wait until the streamed trace's last whole row is at ``until_s`` of session time or later; that time."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if trace_csv.exists():
            lines = trace_csv.read_bytes().splitlines()
            if len(lines) > 1:
                t = float(lines[-1].split(b",")[0])
                if t >= until_s:
                    return t
        time.sleep(0.02)
    raise AssertionError(f"the run did not tick {until_s} s within {timeout_s} s")


def kill(proc: subprocess.Popen) -> None:
    """SIGKILL ``proc`` (if it still runs) and reap it."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGKILL)
    proc.wait(10)
