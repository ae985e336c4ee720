"""docs/control.md's stability block is what the code produces: issue 30's conditions over the layer-on grid, the
springy table off and on, the failing cases and the transparency cost, rendered by
exoframe.experiments.stability_docs (regenerate with ``python -m exoframe.experiments.stability_docs``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from exoframe.experiments import stability_docs as SD

DOC = Path(__file__).resolve().parents[2] / "docs" / "control.md"


def test_the_docs_block_is_the_codes():
    pytest.importorskip("exoframe_mujoco")
    from exoframe.profile import load_profile

    doc = SD.run_docs_cases(load_profile("profiles/demo.toml"), workers=2)
    assert SD.docs_block(DOC) == SD.render(doc), (
        "docs/control.md's stability block differs from the code's: "
        "run `python -m exoframe.experiments.stability_docs`")


def _case(s, law, k, d, p, peaks, reflex=0, w=0.0, sust=10.0, rms=7.0, free=1e-3):
    return {"strategy": s, "contact_law": law, "stiffness_n_m": k, "delay_ticks": d, "passivity": p,
            "bounce_peaks_n": peaks, "contacts": len(peaks), "reflex_trips": reflex, "min_port_energy_j": w,
            "sustained_peak_n": sust, "rms_force_n": rms, "free_rms_error_m": free, "first_touch_peak_n": peaks[0]}


def test_render_counts_each_condition_and_judges_the_bounds_from_the_numbers():
    """A synthetic grid: one growing case, one extra reflex trip, one port below -1 mJ, one bound broken."""
    cases = []
    for s in ("C0", "C1", "C2", "C3"):
        for law in ("hunt-crossley", "elastic"):
            for k in (3e4, 1e5):
                for d in (0, 10, 25, 50):
                    cases.append(_case(s, law, k, d, True, [40.0, 30.0, 20.0]))
        for law in ("hunt-crossley", "elastic"):
            for k in (3e4, 1e5):
                for d in (0, 10, 25, 50):
                    grows = law == "elastic" and k == 1e5
                    cases.append(_case(s, law, k, d, False, [40.0, 60.0, 70.0] if grows else [40.0, 10.0],
                                       w=-0.05 if grows else 0.0, reflex=int(grows and d == 0)))
    by = {(c["strategy"], c["contact_law"], c["stiffness_n_m"], c["delay_ticks"], c["passivity"]): c for c in cases}
    by[("C1", "elastic", 1e5, 10, True)]["bounce_peaks_n"] = [40.0, 30.0, 20.0, 26.5]  # grows by 6.5 N
    by[("C2", "hunt-crossley", 3e4, 25, True)]["reflex_trips"] = 1  # C0 trips none there
    by[("C3", "elastic", 3e4, 50, True)]["min_port_energy_j"] = -2e-3
    by[("C2", "hunt-crossley", 3e4, 0, True)]["sustained_peak_n"] = 8.9  # -11 %: out of the 10 % bound
    text = SD.render({"cases": cases, "params": {"duration_s": 2.4}})
    assert "after the second contact: **47 / 48** (23 / 24 on the springy table; 47 / 48 within 5 N)" in text
    assert "C0 does not also trip: **47 / 48**" in text
    assert "on every tick: **47 / 48**; the lowest is -2.000 mJ (C3, elastic 3e+04 N/m, 50 ticks)" in text
    assert "| C1 | elastic | 1e+05 | 10 | 40.0 / 30.0 / 20.0 / 26.5 | 6.50 |" in text
    assert ("With the layer off, the same 48 cases: the peak condition holds in 36 (12 on the springy table, 24 of "
            "24 on the inelastic one), 0 have a reflex trip C0 does not, and 12 have a port below -1 mJ (lowest "
            "-50.0 mJ)") in text  # C0 trips too, there
    rows = {line.split("|")[1].strip(): line for line in text.splitlines() if line.startswith("| C") and "(" in line}
    assert rows["C2"].endswith("| no |") and rows["C1"].endswith("| yes |"), rows
    assert "10.00 / 8.90 (-11.0 %)" in rows["C2"]
