"""Contact stability of C0-C3 with and without the passivity layer: ``exoframe experiment stability``.

One case is one closed-loop contact session (:func:`exoframe.experiments.contact.run_one`, the same loop as
``experiment contact``) on a table of a stated contact law and stiffness, with a one-way link delay of whole
ticks, the passivity layer (:mod:`exoframe.control.passivity`) on or off. The grid: C0-C3 x {hunt-crossley,
elastic} x {3e4, 1e5 N/m} x {0, 10, 25, 50 ticks} x {off, on}. Cases run in worker processes (each imports and
compiles once and builds its engines per case from warm caches); only the plotted cases return time series.

Per case (the keys of ``--json``'s ``cases``): ``strategy``, ``contact_law``, ``stiffness_n_m``,
``delay_ticks``, ``passivity``, ``bounce_peaks_n`` (each contact's peak |F|, in order: a contact is a run of
ticks with |F| > ``CONTACT_METRIC_N``), ``contacts``, ``reflex_trips`` (``contact_reflex`` faults),
``first_touch_peak_n``, ``sustained_peak_n``, ``rms_force_n``, ``free_rms_error_m`` (contact_metrics) and
``min_port_energy_j`` (the lower of the two ports' observed energies, min over the run, J).
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from exoframe.experiments.bounces import CONTACT_LAWS, bounce_peaks, case_metrics, growing_after_second

__all__ = ["CONTACT_LAWS", "bounce_peaks", "case_metrics", "growing_after_second", "grid", "run_stability"]

STRATEGIES = ("C0", "C1", "C2", "C3")
STIFFNESSES_N_M = (3e4, 1e5)
DELAYS_TICKS = (0, 10, 25, 50)
#: one case's session, s: the first low lobe's touch (about 0.77 s in), its bounces and the pressed contact
CASE_DURATION_S = 2.4
DEFAULT_SLAVE = "mujoco"


def _case(args: tuple) -> dict:
    from exoframe.experiments.contact import CONFIGS, run_contact
    from exoframe.profile import load_profile

    profile_ref, label, law, k, d, pas, slave, duration_s, rate_hz, want_series = args
    profile = load_profile(*profile_ref) if isinstance(profile_ref, tuple) else profile_ref
    series = {} if want_series else None
    res = run_contact(profile, duration_s, rate_hz, configs={label: CONFIGS[label]}, slave=slave,
                      contact_law=law, table_stiffness_n_m=k, link_delay_ticks=d, passivity=pas, series=series)
    m = res[label]
    if want_series:
        s = series[label]
        m["_series"] = {"t_s": s["t_s"], "force_n": s["force_n"], "energy_j": s["energy_j"]}
    return m


def grid(strategies=STRATEGIES, laws=CONTACT_LAWS, stiffnesses=STIFFNESSES_N_M, delays=DELAYS_TICKS,
         passivity=(False, True)) -> list[tuple]:
    """The cases, (strategy, law, stiffness N/m, delay ticks, passivity), in the table's order."""
    return [(s, law, float(k), int(d), bool(p)) for law in laws for k in stiffnesses for d in delays
            for p in passivity for s in strategies]


def plotted(case: tuple) -> bool:
    """The cases whose time series are plotted: the springy 1e5 N/m table, no delay and the longest, both
    passivity settings (force against time and energy against time)."""
    s, law, k, d, p = case
    return law == "elastic" and k == 1e5 and d in (0, max(DELAYS_TICKS))


def run_stability(profile_ref, cases: list[tuple] | None = None, slave: str = DEFAULT_SLAVE,
                  duration_s: float = CASE_DURATION_S, rate_hz: float = 500.0, workers: int | None = None,
                  plot_cases=plotted) -> dict:
    """Run ``cases`` (default :func:`grid`); ``profile_ref``: a loaded profile, or ``(name_or_path, profiles_dir)``
    (loaded in each worker). Returns ``{"cases": [...], "params": {...}}``; a plotted case keeps its series under
    ``_series`` (dropped from the JSON)."""
    cases = cases if cases is not None else grid()
    jobs = [(profile_ref, *c, slave, duration_s, rate_hz, bool(plot_cases(c))) for c in cases]
    n = workers if workers is not None else min(len(jobs), max(1, (os.cpu_count() or 1)))
    if n <= 1:
        results = [_case(j) for j in jobs]
    else:
        with ProcessPoolExecutor(max_workers=n) as ex:
            results = list(ex.map(_case, jobs, chunksize=1))
    name = profile_ref.name if not isinstance(profile_ref, tuple) else profile_ref[0]
    return {"cases": results, "params": {"profile": name, "slave": slave, "duration_s": duration_s,
                                         "rate_hz": rate_hz, "strategies": list(STRATEGIES),
                                         "contact_laws": list(CONTACT_LAWS), "stiffnesses_n_m": list(STIFFNESSES_N_M),
                                         "delays_ticks": list(DELAYS_TICKS), "workers": n}}


def public(doc: dict) -> dict:
    """``doc`` without the plotted series (what ``--json`` prints and ``stability.json`` holds)."""
    return {"cases": [{k: v for k, v in c.items() if not k.startswith("_")} for c in doc["cases"]],
            "params": doc["params"]}


def format_table(doc: dict) -> str:
    """One line per case: its keys, the bounce peaks last."""
    lines = [f"{'case':34s} {'contacts':>8s} {'reflex':>6s} {'1st':>6s} {'sust':>6s} {'RMS':>6s} {'free mm':>7s} "
             f"{'min W (mJ)':>10s}  bounce peaks (N)"]
    for c in doc["cases"]:
        name = (f"{c['strategy']} {c['contact_law'][:7]} {c['stiffness_n_m']:.0e} d{c['delay_ticks']} "
                f"{'on' if c['passivity'] else 'off'}")
        fe = f"{c['free_rms_error_m'] * 1e3:7.2f}" if c["free_rms_error_m"] is not None else f"{'-':>7s}"
        pk = " ".join(f"{p:.0f}" for p in c["bounce_peaks_n"][:8])
        lines.append(f"{name:34s} {c['contacts']:8d} {c['reflex_trips']:6d} {c['first_touch_peak_n']:6.1f} "
                     f"{c['sustained_peak_n']:6.1f} {c['rms_force_n']:6.1f} {fe} {c['min_port_energy_j'] * 1e3:10.2f}"
                     f"  {pk}")
    return "\n".join(lines)


def plot(doc: dict, out_dir: Path) -> list[Path]:
    """Force against time and port energy against time for the plotted cases (``stability.png``)."""
    from exoframe.runtime.plotting import pyplot, save_figure

    shown = [c for c in doc["cases"] if "_series" in c]
    if not shown:
        return []
    plt = pyplot()
    out_dir.mkdir(parents=True, exist_ok=True)
    groups = sorted({(c["delay_ticks"], c["passivity"]) for c in shown})
    fig, axes = plt.subplots(2, len(groups), figsize=(4.2 * len(groups), 6.5), squeeze=False, sharex=True)
    for j, (d, p) in enumerate(groups):
        ax_f, ax_e = axes[0, j], axes[1, j]
        for c in shown:
            if (c["delay_ticks"], c["passivity"]) != (d, p):
                continue
            s = c["_series"]
            ax_f.plot(s["t_s"], s["force_n"], lw=0.9, label=c["strategy"])
            ax_e.plot(s["t_s"], s["energy_j"] * 1e3, lw=0.9, label=c["strategy"])
        ax_f.set_title(f"elastic 1e5 N/m, delay {d} ticks, passivity {'on' if p else 'off'}", fontsize=9)
        ax_f.set_ylabel("|F_ext| (N)")
        ax_e.set_ylabel("min port energy W (mJ)")
        ax_e.set_xlabel("time (s)")
        ax_f.legend(fontsize=7)
    return [save_figure(fig, out_dir / "stability.png", dpi=100)]


def markdown_table(doc: dict, law: str = "elastic", stiffness_n_m: float = 1e5) -> str:
    """The docs' table (docs/control.md): for one contact law and stiffness, each strategy and delay with the
    layer off and on: the first bounce peaks, reflex trips and the lower port energy; and whether the issue's
    conditions hold (peaks non-increasing after the second contact, no reflex trip beyond C0's, W >= -1 mJ)."""
    cases = [c for c in doc["cases"] if c["contact_law"] == law and c["stiffness_n_m"] == stiffness_n_m]
    by = {(c["strategy"], c["delay_ticks"], c["passivity"]): c for c in cases}
    delays = sorted({c["delay_ticks"] for c in cases})
    lines = ["| strategy | delay (ticks) | off: bounce peaks (N) | off: reflex | off: min W (mJ) "
             "| on: bounce peaks (N) | on: reflex | on: min W (mJ) | on: conditions |",
             "|---|---|---|---|---|---|---|---|---|"]

    def peaks(c):
        return " / ".join(f"{p:.0f}" for p in c["bounce_peaks_n"][:6]) + (" ..." if c["contacts"] > 6 else "")

    for s in STRATEGIES:
        for d in delays:
            off, on = by.get((s, d, False)), by.get((s, d, True))
            if off is None or on is None:
                continue
            c0 = by.get(("C0", d, True))
            held = []
            if growing_after_second(on["bounce_peaks_n"]):
                held.append("peaks grow")
            if c0 is not None and on["reflex_trips"] > c0["reflex_trips"]:
                held.append("extra reflex")
            if on["min_port_energy_j"] < -1e-3:
                held.append("W < -1 mJ")
            lines.append(f"| {s} | {d} | {peaks(off)} | {off['reflex_trips']} | {off['min_port_energy_j'] * 1e3:.2f} "
                         f"| {peaks(on)} | {on['reflex_trips']} | {on['min_port_energy_j'] * 1e3:.2f} "
                         f"| {'hold' if not held else ', '.join(held)} |")
    return "\n".join(lines)


def conditions_summary(doc: dict) -> dict:
    """Over C1-C3 with the layer on, how many cases meet each of the issue's conditions (and of how many)."""
    cases = [c for c in doc["cases"] if c["passivity"] and c["strategy"] != "C0"]
    c0 = {(c["contact_law"], c["stiffness_n_m"], c["delay_ticks"]): c for c in doc["cases"]
          if c["passivity"] and c["strategy"] == "C0"}
    key = lambda c: (c["contact_law"], c["stiffness_n_m"], c["delay_ticks"])  # noqa: E731
    return {"cases": len(cases),
            "peaks_non_increasing": sum(not growing_after_second(c["bounce_peaks_n"]) for c in cases),
            "no_extra_reflex": sum(c["reflex_trips"] <= c0[key(c)]["reflex_trips"] for c in cases if key(c) in c0),
            "energy_above_minus_1mj": sum(c["min_port_energy_j"] >= -1e-3 for c in cases)}
