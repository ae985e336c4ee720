"""Table 3's directions (eq. 6-16) on a contact experiment's result: one statement of the force-loop issue's margins
for every slave engine (``exoframe experiment contact --slave NAME``'s ``contact.json``, or
:func:`exoframe.experiments.contact.run_contact`'s dict)."""

from __future__ import annotations

from exoframe.testing.contract import fail


def check_table3_directions(result: dict, name: str = "contact experiment") -> dict:
    """Check C0-C3 in ``result`` against the paper's directions with the stated margins (docs/control.md,
    "7-DOF closed loop"):

    - every configuration: no fault, over 300 contact and 300 free-space ticks, a peak of tens of N (10-60 N: an
      impedance-controlled Panda's, not an impulse);
    - C1: RMS force < 0.7 x C0's, free-space excess over C0 < 0.25 x C2's;
    - C2: RMS force < 0.7 x C0's, free-space error > 2 x C0's;
    - C3: RMS force within 10 % of C2's and < 0.7 x C0's, free-space error < 0.6 x C2's;
    - the sustained peak (after each touch's first 50 ms): C1 < 0.7 x C0's, C2 < 0.6 x C0's, C3 within 10 % of
      C2's and < 0.6 x C0's; the first touches within a factor 1.5 of each other (the surface stopping the
      approach, before feedback can act).

    Raises :class:`~exoframe.exceptions.ConformanceError` naming the broken margin and its numbers; returns
    ``{"rms_force_n", "free_rms_error_m", "sustained_peak_n", "first_touch_peak_n"}`` per configuration.
    """
    from exoframe.experiments.contact import CONFIGS  # the experiment's labels (imported when used)

    for k in CONFIGS:
        m = result[k]
        if not (m["faults"] == 0 and m["contact_ticks"] > 300 and m["free_ticks"] > 300):
            fail(name, f"{k}: faults {m['faults']}, contact ticks {m['contact_ticks']}, free ticks {m['free_ticks']} "
                       "(allowed: 0 faults, > 300 of each)")
        if not 10.0 < m["peak_force_n"] < 60.0:
            fail(name, f"{k}: peak {m['peak_force_n']:.1f} N outside (10, 60) N")
    rms = {k: result[k]["rms_force_n"] for k in CONFIGS}
    free = {k: result[k]["free_rms_error_m"] for k in CONFIGS}
    sus = {k: result[k]["sustained_peak_n"] for k in CONFIGS}
    touch = {k: result[k]["first_touch_peak_n"] for k in CONFIGS}
    margins = (
        ("C1 RMS force < 0.7 x C0's", rms["C1"] < 0.7 * rms["C0"]),
        ("C1 free-space excess over C0 < 0.25 x C2's", free["C1"] - free["C0"] < 0.25 * (free["C2"] - free["C0"])),
        ("C2 RMS force < 0.7 x C0's", rms["C2"] < 0.7 * rms["C0"]),
        ("C2 free-space error > 2 x C0's", free["C2"] > 2.0 * free["C0"]),
        ("C3 RMS force < 1.1 x C2's and < 0.7 x C0's", rms["C3"] < 1.1 * rms["C2"] and rms["C3"] < 0.7 * rms["C0"]),
        ("C3 free-space error < 0.6 x C2's", free["C3"] < 0.6 * free["C2"]),
        ("sustained peak: C1 < 0.7 x C0's and C2 < 0.6 x C0's",
         sus["C1"] < 0.7 * sus["C0"] and sus["C2"] < 0.6 * sus["C0"]),
        ("sustained peak: C3 < 1.1 x C2's and < 0.6 x C0's",
         sus["C3"] < 1.1 * sus["C2"] and sus["C3"] < 0.6 * sus["C0"]),
        ("first touches within a factor 1.5", max(touch.values()) < 1.5 * min(touch.values())),
    )
    for what, ok in margins:
        if not ok:
            fail(name, f"{what} does not hold: RMS {rms}, free-space error {free}, sustained peak {sus}, first "
                       f"touch {touch}")
    return {"rms_force_n": rms, "free_rms_error_m": free, "sustained_peak_n": sus, "first_touch_peak_n": touch}
