"""`exoframe run --slave mujoco` end to end on the demo profile (a short version of the 10 s demo run)."""

import json
from pathlib import Path

import pytest

from exoframe.cli.main import main

ROOT = Path(__file__).resolve().parents[3]


@pytest.mark.parametrize("mode", ["position"])
def test_demo_profile_on_mujoco_runs_without_faults(tmp_path, mode):
    """Position mode tracks the figure-eight within 1 mm RMS, with no fault. (Impedance mode with Franka's
    example gains, 200 N/m, is compliant by design: the hand lags its target by inertia x acceleration / K,
    tens of mm; its session test is the contact reflex's.)"""
    out = tmp_path / "run"
    rc = main(["run", "--profile", str(ROOT / "profiles/demo.toml"), "--slave", "mujoco",
               "--slave-config", json.dumps({"robot": "panda", "control_mode": mode}),
               "--duration", "2", "--clock", "sim", "--out", str(out), "--quiet"])
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["plugins"]["slave"] == "mujoco" and s["ticks"] == 1000
    assert s["faults"] == []
    assert 0 < s["tracking_rms_m"] <= 1e-3, s["tracking_rms_m"]
