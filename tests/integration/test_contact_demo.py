"""The force-feedback demo touches something: the scene presets sit in the mapped workspace, so the default
figure-eight presses into `--scene wall` and the contact demo's table, below the contact reflex, and the
contact demo's report says the force and what the operator felt (F_ref through C3)."""

from __future__ import annotations

import json

import pytest

from exoframe.cli.main import main

pytest.importorskip("exoframe_pybullet")


def _run(tmp_path, name, *args):
    out = tmp_path / name
    rc = main(["run", *args, "--clock", "sim", "--duration", "2.5", "--out", str(out), "--quiet", "--no-record"])
    return rc, json.loads((out / "summary.json").read_text()), out


def test_contact_demo_reports_a_nonzero_force_what_the_operator_felt_and_no_reflex(tmp_path):
    rc, s, out = _run(tmp_path, "cd", "--profile", "contact-demo")
    assert rc == 0
    c, felt = s["contact"], s["operator_feel"]
    assert c["contact_ticks"] > 20 and 1.0 < c["first_touch_peak_n"] and c["peak_force_n"] < 60.0
    assert not [f for f in s["faults"] if f["code"] == "contact_reflex"] and s["faults"] == []
    # lambda_f = 0.5: the operator is sent half the measured force (eq. 7), and C3 blends (alpha < 1) in contact
    assert felt["f_ref_peak_n"] == pytest.approx(0.5 * c["peak_force_n"], rel=0.05)
    assert felt["alpha_min"] < 0.5
    report = (out / "report.md").read_text()
    assert f"contact: peak {c['peak_force_n']:.1f} N" in report and "the operator felt" in report
    assert "force-blend" in report


def test_the_default_path_touches_the_wall_preset_below_the_reflex(tmp_path):
    rc, s, _ = _run(tmp_path, "w", "--scene", "wall")
    assert rc == 0
    assert s["contact"]["contact_ticks"] > 10 and s["contact"]["peak_force_n"] > 1.0
    assert [f["code"] for f in s["faults"]] == []
