"""``exoframe bench --json`` prints one JSON document on stdout and nothing else, whatever the libraries the
benchmarks load print themselves (pybullet's C-level build banner, viser's server banner)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_bench_json_stdout_is_one_document():
    p = subprocess.run([sys.executable, "-m", "exoframe.cli.main", "bench", "--profile", "profiles/demo.toml",
                        "--ticks", "200", "--only", "view", "--subsystem-n", "100", "--paced-seconds", "0", "--json"],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)  # raises on any stray line
    assert doc["ticks"] > 0 and doc["total"]["p50_us"] > 0
