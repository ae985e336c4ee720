"""docs/control.md's Table 3 is what the code produces: the contact experiment on both engines, rendered by
exoframe.experiments.table3 (regenerate with ``python -m exoframe.experiments.table3``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from exoframe.experiments import table3
from exoframe.profile import load_profile

pytest.importorskip("exoframe_mujoco")
pytest.importorskip("exoframe_pybullet")
DOC = Path(__file__).resolve().parents[2] / "docs" / "control.md"


def test_the_docs_table_is_the_codes():
    results = table3.run_table3(load_profile("profiles/demo.toml"))
    assert table3.docs_table(DOC) == table3.render(results), (
        "docs/control.md's Table 3 differs from the code's: run `python -m exoframe.experiments.table3`")


def test_render_states_each_claim_from_the_numbers():
    def m(first, sust, rms, fe):
        return {"first_touch_peak_n": first, "sustained_peak_n": sust, "rms_force_n": rms, "free_rms_error_m": fe,
                "faults": 0}

    r = {"C0": m(30, 20, 16, 1e-3), "C1": m(30, 13, 9.6, 1.2e-3), "C2": m(30, 11, 8, 3e-3), "C3": m(31, 11, 8, 1.1e-3)}
    text = table3.render({"pybullet": r, "mujoco": r})
    assert "little contact improvement\"*: does not hold; C1 gives 80%" in text
    r["C1"] = m(30, 19, 15, 1e-3)  # C1 barely lowers the force: the claim then holds
    assert "little contact improvement\"*: holds" in table3.render({"pybullet": r, "mujoco": r})
