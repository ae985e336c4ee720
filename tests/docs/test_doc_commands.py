"""Every command line README.md and docs/*.md show runs, short, in a sandbox, and none crashes.

The lines are extracted from the shell blocks (doc_commands.py); the synopses run through their expansions;
all of it runs in one runner process (doc_runner.py) in a sandbox holding what the docs assume (a clone's
``profiles/``, ``runs/demo`` from ``make demo``, the calibration data, a bad profile). A second test plants a
crash like ``exoframe replay``'s and checks the same machinery fails on it.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from dataclasses import asdict
from pathlib import Path

import doc_commands as dc
import pytest

HERE = Path(__file__).resolve().parent
RUNNER = HERE / "doc_runner.py"
BAD_PROFILE = 'name = "bad"\n[arm]\nupper_arm_mm = 120\nforearm_mm = 256.0\n'


def make_sandbox(tmp: Path) -> Path:
    """A directory laid out as the docs assume: a clone's profiles/, the data files the docs name."""
    box = tmp / "box"
    box.mkdir()
    (box / "profiles").symlink_to(dc.ROOT / "profiles")
    shutil.copy(dc.ROOT / "tests/data/rheostat_upper.csv", box / "upper.csv")
    shutil.copy(dc.ROOT / "tests/data/repeatability.csv", box / "wearings.csv")
    (box / "bad.toml").write_text(BAD_PROFILE)
    return box


def run_plan(runs, box: Path, env_extra: dict | None = None, timeout_s: float = 900) -> list[dict]:
    plan = [(label, [asdict(s) for s in steps]) for label, steps in runs]
    (box / "plan.json").write_text(json.dumps(plan))
    env = {**os.environ, "EXOFRAME_PROFILES_DIR": str(box / "user-profiles"), **(env_extra or {})}
    subprocess.run([sys.executable, str(RUNNER), "plan.json", "results.json"], cwd=box, env=env, timeout=timeout_s,
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return json.loads((box / "results.json").read_text())


def failures(results: list[dict]) -> list[str]:
    out = []
    for r in results:
        why = []
        if r["traceback"]:
            why.append("crashed:\n" + r["traceback"][-2500:])
        elif r["rc"] not in r["ok_rc"]:
            why.append(f"exit code {r['rc']} (accepted {r['ok_rc']}):\n{r['output'][-1500:]}")
        if r["missing"]:
            why.append(f"output lacks {r['missing']}:\n{r['output'][-1500:]}")
        if why:
            out.append(f"[{r['label']}] exoframe {' '.join(r['argv'])}: " + "\n".join(why))
    return out


def test_docs_and_expansions_agree():
    lines = dc.all_doc_lines()
    assert len(lines) > 20 and any(d.text == "make demo" for d in lines)
    runs, problems = dc.plan(lines, check_stale=True)
    assert not problems, "\n".join(problems)


def test_every_documented_command_runs(tmp_path):
    runs, problems = dc.plan(dc.all_doc_lines(), check_stale=True)
    assert not problems, "\n".join(problems)
    box = make_sandbox(tmp_path)
    results = run_plan(runs, box)
    assert len(results) == sum(len(steps) for _, steps in runs), "the runner stopped early"
    bad = failures(results)
    slowest = sorted(results, key=lambda r: -r["seconds"])[:5]
    print("slowest:", [(" ".join(r["argv"][:3]), r["seconds"]) for r in slowest])
    assert not bad, "\n\n".join(bad)
    assert (box / "runs/demo/report.md").is_file() and (box / "runs/rp2/summary.json").is_file()
    for station in ("net-slave", "net-master"):  # networked stations write their report like in-process runs
        assert (box / "runs" / station / "report.md").is_file(), station


def test_a_planted_crash_fails_the_doc_test(tmp_path):
    doc = tmp_path / "planted.md"
    doc.write_text("A page with two commands:\n\n    exoframe profile list\n    exoframe plugins --nonsense\n")
    lines = dc.extract(doc)
    assert [d.text for d in lines] == ["exoframe profile list", "exoframe plugins --nonsense"]
    runs, problems = dc.plan(lines)
    assert not problems
    box = make_sandbox(tmp_path)
    results = run_plan(runs, box, {"DOCTEST_PLANT": "exoframe.cli.profile_cmd:cmd_list"})
    bad = failures(results)
    assert len(bad) == 2, bad
    assert "crashed" in bad[0] and "AttributeError" in bad[0] and "profile list" in bad[0]
    assert "exit code 2" in bad[1] and "--nonsense" in bad[1]
    clean = failures(run_plan(runs[:1], box))  # the same line without the plant passes
    assert clean == []


def test_a_synopsis_without_runs_and_an_unexercised_option_are_reported(tmp_path):
    doc = tmp_path / "new.md"
    doc.write_text("    exoframe frobnicate FILE [--fast]\n\n    exoframe plugins [--json] [--check] [--wide]\n")
    _, problems = dc.plan(dc.extract(doc), {"exoframe plugins [--json] [--check] [--wide]": "plugins"})
    assert len(problems) == 2
    assert "frobnicate" in problems[0] and "placeholders" in problems[0]
    assert "--wide" in problems[1]


@pytest.mark.parametrize("text,synopsis", [("exoframe record info runs/demo/run.mcap", False),
                                           ("exoframe record info FILE", True),
                                           ("exoframe run --clock sim|real", True),
                                           ("exoframe run ... --view 0", True),
                                           ("exoframe exo fk --q=0.35,0.15,0,1.4,0,0,0 --json", False)])
def test_synopsis_detection(text, synopsis):
    assert dc.is_synopsis(text) is synopsis
