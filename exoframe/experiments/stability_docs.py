"""docs/control.md's stability results, regenerated from the code: issue 30's conditions over the layer-on grid,
the springy table's cases with the layer off and on, the cases that fail, and the layer's transparency cost.

``tests/unit/test_stability_docs.py`` runs :func:`run_docs_cases` and fails when the block in docs/control.md
(between its ``stability`` markers) differs from :func:`render`. Regenerate it with
``python -m exoframe.experiments.stability_docs``."""

from __future__ import annotations

from pathlib import Path

from exoframe.experiments.bounces import growing_after_second
from exoframe.experiments.docs_block import read_block, replace_block

BEGIN = "<!-- stability:begin (exoframe.experiments.stability_docs.render) -->"
END = "<!-- stability:end -->"
#: the transparency bounds the issue states: sustained peak and RMS force within 10 %, free-space error at most
#: 5 % higher, with the layer against without it
TRANSPARENCY_REL = 0.10
FREE_ERROR_REL = 0.05
#: a case's port energy may not go below this, J (issue 30)
ENERGY_FLOOR_J = -1e-3


def docs_cases() -> list[tuple]:
    """The cases behind the block: the whole grid, the layer off and on (128 cases, about 50 s over two
    workers)."""
    from exoframe.experiments.stability import grid

    return grid()


def run_docs_cases(profile, workers: int | None = None) -> dict:
    """:func:`~exoframe.experiments.stability.run_stability` over :func:`docs_cases`."""
    from exoframe.experiments.stability import run_stability

    return run_stability(profile, docs_cases(), workers=workers, plot_cases=lambda c: False)


def _key(c: dict) -> tuple:
    return c["strategy"], c["contact_law"], c["stiffness_n_m"], c["delay_ticks"], c["passivity"]


def _peaks(c: dict, n: int = 7) -> str:
    p = c["bounce_peaks_n"]
    return " / ".join(f"{x:.1f}" for x in p[:n]) + (" ..." if len(p) > n else "")


def _pct(on: float, off: float) -> str:
    return f"{100.0 * (on / off - 1.0):+.1f} %"


def render(doc: dict) -> str:
    """The block's markdown for a :func:`run_docs_cases` result, every number rounded as printed."""
    from exoframe.experiments.stability import markdown_table

    by = {_key(c): c for c in doc["cases"]}
    on = [c for c in doc["cases"] if c["passivity"] and c["strategy"] != "C0"]

    def c0(c):  # C0 in the same case, the layer as in c
        return by[("C0", c["contact_law"], c["stiffness_n_m"], c["delay_ticks"], c["passivity"])]

    off = [c for c in doc["cases"] if not c["passivity"] and c["strategy"] != "C0"]
    holds = [c for c in on if not growing_after_second(c["bounce_peaks_n"])]
    off_holds = [c for c in off if not growing_after_second(c["bounce_peaks_n"])]
    elastic = [c for c in on if c["contact_law"] == "elastic"]
    within5 = [c for c in on if not growing_after_second(c["bounce_peaks_n"], 5.0)]
    reflex = [c for c in on if c["reflex_trips"] <= c0(c)["reflex_trips"]]
    passive = [c for c in on if c["min_port_energy_j"] >= ENERGY_FLOOR_J]
    low = min(on, key=lambda c: c["min_port_energy_j"])
    lines = [
        f"Over C1-C3 with the layer on ({len(on)} cases, MuJoCo, {doc['params']['duration_s']:g} s each):",
        "",
        f"- bounce peaks no higher than the one before after the second contact: **{len(holds)} / {len(on)}** "
        f"({sum(c['contact_law'] == 'elastic' for c in holds)} / {len(elastic)} on the springy table; "
        f"{len(within5)} / {len(on)} within 5 N);",
        f"- no reflex trip that C0 does not also trip: **{len(reflex)} / {len(on)}**;",
        f"- each port's observed energy at or above {ENERGY_FLOOR_J * 1e3:g} mJ on every tick: "
        f"**{len(passive)} / {len(on)}**; the lowest is {low['min_port_energy_j'] * 1e3:.3f} mJ "
        f"({low['strategy']}, {low['contact_law']} {low['stiffness_n_m']:.0e} N/m, {low['delay_ticks']} ticks).",
        "",
        f"With the layer off, the same {len(off)} cases: the peak condition holds in {len(off_holds)} "
        f"({sum(c['contact_law'] == 'elastic' for c in off_holds)} on the springy table, "
        f"{sum(c['contact_law'] != 'elastic' for c in off_holds)} of "
        f"{sum(c['contact_law'] != 'elastic' for c in off)} on the inelastic one), "
        f"{sum(c['reflex_trips'] > c0(c)['reflex_trips'] for c in off)} have a reflex trip C0 does not, and "
        f"{sum(c['min_port_energy_j'] < ENERGY_FLOOR_J for c in off)} have a port below "
        f"{ENERGY_FLOOR_J * 1e3:g} mJ (lowest {min(c['min_port_energy_j'] for c in off) * 1e3:.1f} mJ).",
        "",
        "The springy 1e5 N/m table (\"min W\" is the lower of the two ports' observed energies, min over the run):",
        "",
        markdown_table(doc),
        "",
        "The cases whose peaks rise after the second contact (layer on):",
        "",
        "| strategy | contact law | K (N/m) | delay (ticks) | bounce peaks (N) | largest rise (N) |",
        "|---|---|---|---|---|---|",
    ]
    for c in on:
        rise = growing_after_second(c["bounce_peaks_n"])
        if rise:
            p = c["bounce_peaks_n"]
            worst = max(p[i] - p[i - 1] for i in rise)
            lines.append(f"| {c['strategy']} | {c['contact_law']} | {c['stiffness_n_m']:.0e} | {c['delay_ticks']} "
                         f"| {_peaks(c)} | {worst:.2f} |")
    lines += ["", "Transparency on the default (Hunt-Crossley, 3e4 N/m) table with no delay, the layer off / on "
              f"(bounds: sustained peak and RMS within {TRANSPARENCY_REL:.0%}, free-space error at most "
              f"{FREE_ERROR_REL:.0%} higher):", "",
              "| config | sustained peak (N) | RMS F (N) | free err (mm) | within the bounds |",
              "|---|---|---|---|---|"]
    for s in ("C0", "C1", "C2", "C3"):
        a, b = by[(s, "hunt-crossley", 3e4, 0, False)], by[(s, "hunt-crossley", 3e4, 0, True)]
        ok = (abs(b["sustained_peak_n"] / a["sustained_peak_n"] - 1.0) <= TRANSPARENCY_REL
              and abs(b["rms_force_n"] / a["rms_force_n"] - 1.0) <= TRANSPARENCY_REL
              and b["free_rms_error_m"] <= (1.0 + FREE_ERROR_REL) * a["free_rms_error_m"])
        lines.append(f"| {s} | {a['sustained_peak_n']:.2f} / {b['sustained_peak_n']:.2f} "
                     f"({_pct(b['sustained_peak_n'], a['sustained_peak_n'])}) | {a['rms_force_n']:.2f} / "
                     f"{b['rms_force_n']:.2f} ({_pct(b['rms_force_n'], a['rms_force_n'])}) | "
                     f"{a['free_rms_error_m'] * 1e3:.3f} / {b['free_rms_error_m'] * 1e3:.3f} "
                     f"({_pct(b['free_rms_error_m'], a['free_rms_error_m'])}) | {'yes' if ok else 'no'} |")
    return "\n".join(lines)


def docs_block(path: Path) -> str:
    """The text between the markers in ``path`` (docs/control.md)."""
    return read_block(path, BEGIN, END)


def write_docs_block(path: Path, doc: dict) -> None:
    """Replace the text between the markers in ``path`` with :func:`render` of ``doc``."""
    replace_block(path, BEGIN, END, render(doc))


if __name__ == "__main__":  # regenerate docs/control.md's block: python -m exoframe.experiments.stability_docs
    from exoframe.profile import load_profile

    target = Path(__file__).resolve().parents[2] / "docs" / "control.md"
    write_docs_block(target, run_docs_cases(load_profile("profiles/demo.toml")))
    print(f"wrote the stability block of {target}")
