"""``exoframe bench --cli``: how long the commands take as whole processes, against what they must take.

Two ratios, each the median of ``rounds`` measurements taken interleaved in one run (the host is shared and
noisy: a ratio from one run, with the absolute seconds beside it):

* **help**: ``exoframe --help``'s whole process against a bare interpreter's start (``python -c pass``);
* **run**: a sim-clock ``exoframe run --clock sim --duration D`` (the default demo profile, headless pybullet,
  every output: report, plots, trace, MCAP) as a whole process against its own loop's ``wall_time_s``
  (its ``summary.json``): everything else is start-up and outputs.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: the sim-clock run's length, s of session time
RUN_DURATION_S = 4.0


def exoframe_command(python: str | None = None) -> list[str]:
    """The ``exoframe`` console script beside ``python`` (default: this interpreter), or ``python -c`` its entry."""
    python = python or sys.executable
    script = Path(python).parent / "exoframe"
    if script.is_file():
        return [str(script)]
    return [python, "-c", "import sys; from exoframe.cli.main import main; sys.exit(main())"]


def _timed(cmd: list[str], env: dict | None = None) -> float:
    """Seconds from the process's start to its exit (it must exit 0; its output is discarded)."""
    t0 = time.perf_counter()
    p = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, check=False)
    dt = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited with {p.returncode}: "
                           f"{p.stderr.decode(errors='replace').strip()[-500:]}")
    return dt


def measure_round(duration_s: float = RUN_DURATION_S, env: dict | None = None, python: str | None = None) -> dict:
    """One round: the bare interpreter, ``exoframe --help``, and the sim-clock run (seconds, and the run's
    ``wall_time_s``)."""
    python = python or sys.executable
    exo = exoframe_command(python)
    bare = _timed([python, "-c", "pass"], env)
    help_s = _timed(exo + ["--help"], env)
    with tempfile.TemporaryDirectory(prefix="exoframe-bench-cli-") as tmp:
        out = Path(tmp) / "run"
        run_s = _timed(exo + ["run", "--clock", "sim", "--duration", f"{duration_s:g}", "--quiet",
                              "--out", str(out)], env)
        wall = float(json.loads((out / "summary.json").read_text())["wall_time_s"])
    return {"bare_s": bare, "help_s": help_s, "run_s": run_s, "loop_wall_s": wall,
            "help_ratio": help_s / bare, "run_ratio": run_s / wall}


def summarize(rounds: list[dict]) -> dict:
    """The medians over ``rounds`` of every figure (each ratio is the median of the rounds' ratios)."""
    keys = rounds[0].keys()
    return {k: statistics.median(r[k] for r in rounds) for k in keys}


def bench_cli(rounds: int = 3, duration_s: float = RUN_DURATION_S) -> dict:
    """``rounds`` interleaved rounds of :func:`measure_round`; ``{"rounds": [...], "median": {...}}``."""
    from exoframe import progress

    done = [measure_round(duration_s, env=dict(os.environ))
            for _ in progress.over(range(rounds), "bench --cli", label=lambda i: f"round {i + 1}")]
    return {"duration_s": duration_s, "rounds": done, "median": summarize(done)}


#: the goals the ratios are held to (issue 31): help within 6x a bare interpreter, the run within 2.5x its loop
HELP_GOAL, RUN_GOAL = 6.0, 2.5


def format_cli(res: dict) -> str:
    """The two ratios (medians) with the absolute seconds beside them."""
    m, n = res["median"], len(res["rounds"])
    return "\n".join([
        f"command start-up (medians of {n} interleaved rounds):",
        f"  exoframe --help        {m['help_s']:6.2f} s  vs python -c pass {m['bare_s']:6.3f} s: "
        f"{m['help_ratio']:5.2f}x (goal <= {HELP_GOAL:g}x)",
        f"  exoframe run {res['duration_s']:g} s sim  {m['run_s']:6.2f} s  vs its loop's wall_time_s "
        f"{m['loop_wall_s']:6.3f} s: {m['run_ratio']:5.2f}x (goal <= {RUN_GOAL:g}x)"])
