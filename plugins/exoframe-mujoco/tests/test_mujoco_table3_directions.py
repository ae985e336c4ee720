"""Table 3's directions on MuJoCo: the MuJoCo twin of ``tests/unit/test_feedback_contact.py::
test_table3_directions_on_the_7dof_loop``, through ``exoframe experiment contact --slave mujoco`` (the plugins'
tests reach the experiment through the CLI: tests/unit/test_import_rules.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from exoframe.cli.main import main

CONFIGS = ("C0", "C1", "C2", "C3")


@pytest.fixture(scope="module")
def table3(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("contact")
    profile = Path(__file__).resolve().parents[3] / "profiles" / "demo.toml"
    assert main(["experiment", "contact", "--slave", "mujoco", "--duration", "2.4", "--profile", str(profile),
                 "--out", str(out)]) == 0
    return json.loads((out / "contact.json").read_text())


def test_table3_directions_on_the_7dof_loop_on_mujoco(table3):
    """The same 2.4 s run and the same margins as pybullet's test (docs/control.md, "7-DOF closed loop"), on the
    default table (3e4 N/m, Hunt-Crossley 667 s/m: nearly inelastic at the touch, sustained while pressed).
    C1: RMS < 0.7 x C0's, free-space excess over C0 < 0.25 x C2's; C2: RMS < 0.7 x C0's, free-space error
    > 2 x C0's; C3: RMS within 10 % of C2's and < 0.7 x C0's, free-space error < 0.6 x C2's; the sustained
    peak: C1 < 0.7 x C0's, C2 < 0.6 x C0's, C3 within 10 % of C2's and < 0.6 x C0's; first touches within 1.5x."""
    r = table3
    assert r["params"]["slave"] == "mujoco"
    assert r["params"]["scene"]["obstacles"][0]["contact_dissipation_s_m"] > 0.0
    rms = {k: r[k]["rms_force_n"] for k in CONFIGS}
    free = {k: r[k]["free_rms_error_m"] for k in CONFIGS}
    for k in CONFIGS:
        m = r[k]
        assert m["faults"] == 0 and m["contact_ticks"] > 300 and m["free_ticks"] > 300
        assert 10.0 < m["peak_force_n"] < 60.0  # tens of N, an impedance-controlled Panda's, not an impulse
    assert rms["C1"] < 0.7 * rms["C0"]
    assert free["C1"] - free["C0"] < 0.25 * (free["C2"] - free["C0"])
    assert rms["C2"] < 0.7 * rms["C0"]
    assert free["C2"] > 2.0 * free["C0"]
    assert rms["C3"] < 1.1 * rms["C2"] and rms["C3"] < 0.7 * rms["C0"]
    assert free["C3"] < 0.6 * free["C2"]
    sus = {k: r[k]["sustained_peak_n"] for k in CONFIGS}
    assert sus["C1"] < 0.7 * sus["C0"] and sus["C2"] < 0.6 * sus["C0"]
    assert sus["C3"] < 1.1 * sus["C2"] and sus["C3"] < 0.6 * sus["C0"]
    touch = [r[k]["first_touch_peak_n"] for k in CONFIGS]
    assert max(touch) < 1.5 * min(touch)
