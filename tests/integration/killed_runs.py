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


def _children(pid: int) -> list[int]:
    """The pids whose parent is ``pid`` (from /proc)."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    out.append(int(d.name))
            except (OSError, IndexError, ValueError):
                pass
    return out


def _running(pid: int) -> bool:
    """True while ``pid`` exists and is not a zombie (an orphan's reaper may be slow, or absent)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


def _describe(pid: int) -> str:
    try:
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        wchan = Path(f"/proc/{pid}/wchan").read_text()
        return f"{cmd.strip()} (state {state}, wchan {wchan})"
    except OSError as err:
        return str(err)


def kill(proc: subprocess.Popen, wait_children_s: float = 0.0) -> None:
    """SIGKILL ``proc`` (if it still runs) and reap it; ``wait_children_s`` > 0: then wait (that long at most)
    for the child processes it had, such as the orphaned trace writer finishing its files, to end."""
    kids = _children(proc.pid) if wait_children_s > 0 and proc.poll() is None else []
    if proc.poll() is None:
        proc.send_signal(signal.SIGKILL)
    proc.wait(10)
    deadline = time.monotonic() + wait_children_s
    while any(_running(k) for k in kids):
        if time.monotonic() > deadline:
            left = {k: _describe(k) for k in kids if _running(k)}
            raise AssertionError(f"the killed run's child processes still ran {wait_children_s} s later: {left}")
        time.sleep(0.05)
