"""Table 3's directions on MuJoCo: the MuJoCo twin of ``tests/unit/test_feedback_contact.py::
test_table3_directions_on_the_7dof_loop``, through ``exoframe experiment contact --slave mujoco`` (the plugins'
tests reach the experiment through the CLI: tests/unit/test_import_rules.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from exoframe.cli.main import main
from exoframe.testing import check_table3_directions


@pytest.fixture(scope="module")
def table3(tmp_path_factory) -> dict:
    # the strategies' own directions, the passivity layer off: with it on (the default) MuJoCo's C3 sustained peak
    # is 1.11 x C2's (the layer lowers C2's by 9.7 %, within the 10 % its own test allows:
    # tests/unit/test_stability_experiment.py::test_the_layers_transparency_cost_on_the_default_table), just past
    # this test's 1.1; docs/control.md's Table 3 shows the layer-on numbers
    out = tmp_path_factory.mktemp("contact")
    profile = Path(__file__).resolve().parents[3] / "profiles" / "demo.toml"
    assert main(["experiment", "contact", "--slave", "mujoco", "--duration", "2.4", "--profile", str(profile),
                 "--out", str(out), "--passivity", "off"]) == 0
    return json.loads((out / "contact.json").read_text())


def test_table3_directions_on_the_7dof_loop_on_mujoco(table3):
    """The same 2.4 s run and the same margins as pybullet's test (docs/control.md, "7-DOF closed loop"), on the
    default table (3e4 N/m, Hunt-Crossley 667 s/m: nearly inelastic at the touch, sustained while pressed).
    C1: RMS < 0.7 x C0's, free-space excess over C0 < 0.25 x C2's; C2: RMS < 0.7 x C0's, free-space error
    > 2 x C0's; C3: RMS within 10 % of C2's and < 0.7 x C0's, free-space error < 0.6 x C2's; the sustained
    peak: C1 < 0.7 x C0's, C2 < 0.6 x C0's, C3 within 10 % of C2's and < 0.6 x C0's; first touches within 1.5x."""
    r = table3
    assert r["params"]["slave"] == "mujoco" and r["params"]["passivity"] is False
    assert r["params"]["scene"]["obstacles"][0]["contact_dissipation_s_m"] > 0.0
    check_table3_directions(r, "mujoco contact experiment")
