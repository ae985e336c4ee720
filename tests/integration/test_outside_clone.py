"""`exoframe run` and `exoframe experiment contact` from a directory outside the clone: the default profile is
the demo shipped inside the package (package data), found by name, never a path relative to the clone."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
EXOFRAME = [sys.executable, "-m", "exoframe.cli.main"]


def _run(args, cwd, timeout=300):
    env = {**os.environ, "EXOFRAME_PROFILES_DIR": str(cwd / "no-profiles-here")}
    return subprocess.run(EXOFRAME + args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


def test_run_and_contact_from_outside_the_clone(tmp_path):
    assert ROOT not in tmp_path.parents and not (tmp_path / "profiles").exists()
    r = _run(["run", "--clock", "sim", "--duration", "0.4", "--out", "r1", "--quiet", "--no-record"], tmp_path)
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "r1" / "summary.json").read_text())
    assert summary["ticks"] == 200 and summary["faults"] == []
    assert (tmp_path / "r1" / "report.md").is_file()
    c = _run(["experiment", "contact", "--duration", "0.3", "--out", "c", "--json"], tmp_path)
    assert c.returncode == 0, c.stderr
    result = json.loads(c.stdout)
    assert (tmp_path / "c" / "contact.json").is_file() and result


def test_profile_list_shows_the_shipped_examples(tmp_path):
    r = _run(["profile", "list"], tmp_path)
    assert r.returncode == 0, r.stderr
    shipped = r.stdout.split("# shipped examples", 1)[1]
    names = [line.split()[0] for line in shipped.splitlines()[1:] if line.strip()]
    assert names == sorted(p.stem for p in (ROOT / "profiles").glob("*.toml")) and "demo" in names
    assert "INVALID" not in shipped


def test_lookup_order_own_profile_shadows_the_example_and_writers_never_pick_the_example(tmp_path):
    from exoframe.profile import SHIPPED_PROFILES_DIR, resolve_profile_path

    assert resolve_profile_path("demo", tmp_path) == SHIPPED_PROFILES_DIR / "demo.toml"
    assert resolve_profile_path("demo", tmp_path, shipped=False) == tmp_path / "demo.toml"
    (tmp_path / "demo.toml").write_text((ROOT / "profiles" / "demo.toml").read_text())
    assert resolve_profile_path("demo", tmp_path) == tmp_path / "demo.toml"
    assert resolve_profile_path("profiles/demo.toml", tmp_path) == Path("profiles/demo.toml")


def test_the_package_data_names_the_shipped_profiles():
    import tomllib

    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["exoframe"]
    assert "profiles/*.toml" in data
    assert (ROOT / "exoframe" / "profiles").resolve() == (ROOT / "profiles").resolve()
