"""``exoframe experiment stability``: a short subset of its grid, asserting issue 30's "Done when" conditions
that the layer meets (MuJoCo Panda, the contact experiment's operator and table; one case ~1 s of CPU)."""

from __future__ import annotations

import pytest

from exoframe.experiments.stability import bounce_peaks, growing_after_second, run_stability
from exoframe.profile import load_profile

pytest.importorskip("exoframe_mujoco")

KEYS = {"strategy", "contact_law", "stiffness_n_m", "delay_ticks", "passivity", "bounce_peaks_n", "contacts",
        "reflex_trips", "first_touch_peak_n", "sustained_peak_n", "rms_force_n", "free_rms_error_m",
        "min_port_energy_j"}


@pytest.fixture(scope="module")
def elastic():
    """The springy 1e5 N/m table (Kelvin-Voigt), no delay and 50 ticks, C0 and C1-C3 with the layer, C1 without."""
    prof = load_profile("profiles/demo.toml")
    cases = [(s, "elastic", 1e5, d, True) for d in (0, 50) for s in ("C0", "C1", "C2", "C3")]
    cases += [("C1", "elastic", 1e5, 0, False)]
    doc = run_stability(prof, cases, workers=1, plot_cases=lambda c: False)
    return {(c["strategy"], c["delay_ticks"], c["passivity"]): c for c in doc["cases"]}


def test_every_case_has_the_issues_keys(elastic):
    for c in elastic.values():
        assert KEYS <= set(c), KEYS - set(c)
        assert c["contacts"] == len(c["bounce_peaks_n"])


def test_without_the_layer_c1s_bounce_grows_on_the_springy_table(elastic):
    """The scene exercises the problem: C1's second bounce is well above its first and the 60 N reflex trips
    (C0 on the same table decays). The contact-rate removal is on (the default) in both arms: it alone does
    not stop this growth."""
    off = elastic[("C1", 0, False)]["bounce_peaks_n"]
    assert off[1] > off[0] + 5.0 and max(off) > 60.0, off
    assert elastic[("C1", 0, False)]["reflex_trips"] >= 1
    c0 = elastic[("C0", 0, True)]["bounce_peaks_n"]
    assert c0[2] < c0[1] < c0[0], c0  # C0's bounces decay (its last contact is the press)


def test_with_the_layer_c1_stops_growing_after_the_second_contact(elastic):
    on = elastic[("C1", 0, True)]
    assert not growing_after_second(on["bounce_peaks_n"]), on["bounce_peaks_n"]
    assert max(on["bounce_peaks_n"]) < max(elastic[("C1", 0, False)]["bounce_peaks_n"]) - 5.0


@pytest.mark.parametrize("delay", [0, 50])
def test_with_the_layer_no_extra_reflex_trips_and_the_ports_stay_passive(elastic, delay):
    c0 = elastic[("C0", delay, True)]
    for s in ("C1", "C2", "C3"):
        c = elastic[(s, delay, True)]
        assert c["reflex_trips"] <= c0["reflex_trips"], (s, delay)
        assert c["min_port_energy_j"] >= -1e-3, (s, delay, c["min_port_energy_j"])
    # observed without the layer, C1's ports do go below it: the bound is not met by construction alone
    assert elastic[("C1", 0, False)]["min_port_energy_j"] < -1e-3


def test_the_layers_transparency_cost_on_the_default_table():
    """The inelastic (Hunt-Crossley) 3e4 N/m table, no delay: the layer changes C0-C3's sustained peak and RMS
    force by at most 10 % and raises free-space error by at most 5 %."""
    prof = load_profile("profiles/demo.toml")
    cases = [(s, "hunt-crossley", 3e4, 0, p) for s in ("C0", "C1", "C2", "C3") for p in (False, True)]
    by = {(c["strategy"], c["passivity"]): c for c in run_stability(prof, cases, workers=1,
                                                                    plot_cases=lambda c: False)["cases"]}
    for s in ("C0", "C1", "C2", "C3"):
        off, on = by[(s, False)], by[(s, True)]
        for k in ("sustained_peak_n", "rms_force_n"):
            assert on[k] == pytest.approx(off[k], rel=0.10), (s, k, off[k], on[k])
        assert on["free_rms_error_m"] <= 1.05 * off["free_rms_error_m"], (s, off["free_rms_error_m"],
                                                                          on["free_rms_error_m"])
        assert on["reflex_trips"] == off["reflex_trips"] == 0


def test_bounce_peaks_splits_contacts_at_the_contact_threshold():
    assert bounce_peaks([0, 3, 5, 0.2, 0, 7, 2, 0, 0.4, 1.0]) == [5.0, 7.0, 1.0]
    assert bounce_peaks([0.0, 0.1]) == []
    assert growing_after_second([40, 50, 45, 30]) == [] and growing_after_second([40, 50, 45, 46]) == [3]


def _bounce_governor(prof, tau_s):
    saf = prof.safety
    pas = saf.passivity.model_copy(update={"bounce_damping_s": tau_s})
    return prof.model_copy(update={"safety": saf.model_copy(update={"passivity": pas})})


def test_the_bounce_governor_stops_growth_the_force_path_layer_alone_leaves():
    """Three springy-table cases, one per strategy, whose bounce grows after the second contact with the
    force-path layer alone (``bounce_damping_s = 0``) and does not with the bounce governor (the default); C0 (no
    force path) is the same run with and without it. The ports stay passive and no reflex trips in either."""
    prof = load_profile("profiles/demo.toml")
    assert prof.safety.passivity.bounce_damping_s > 0.0
    cases = [("C1", "elastic", 1e5, 50, True), ("C2", "elastic", 1e5, 25, True), ("C3", "elastic", 1e5, 25, True),
             ("C0", "elastic", 1e5, 0, True)]
    docs = {}
    for name, p in (("on", prof), ("off", _bounce_governor(prof, 0.0))):
        got = run_stability(p, cases, workers=1, plot_cases=lambda c: False)["cases"]
        docs[name] = {(c["strategy"], c["stiffness_n_m"], c["delay_ticks"]): c for c in got}
    for key in [(s, k, d) for s, _, k, d, _ in cases if s != "C0"]:
        on, off = docs["on"][key], docs["off"][key]
        assert growing_after_second(off["bounce_peaks_n"]), (key, off["bounce_peaks_n"])
        assert not growing_after_second(on["bounce_peaks_n"]), (key, on["bounce_peaks_n"])
        assert on["reflex_trips"] == 0 and on["min_port_energy_j"] >= -1e-3, key
    c0_on, c0_off = docs["on"][("C0", 1e5, 0)], docs["off"][("C0", 1e5, 0)]
    assert c0_on["bounce_peaks_n"] == c0_off["bounce_peaks_n"] and c0_on["rms_force_n"] == c0_off["rms_force_n"]
