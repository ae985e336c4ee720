"""docs/control.md's Table 3, regenerated from the code: ``experiment contact`` on both engines, the first touch
and the sustained peak apart, and which of the paper's claims the numbers support.

``tests/unit/test_table3_docs.py`` runs :func:`run_table3` and fails when the table in docs/control.md (between
its ``table3`` markers) differs from :func:`render`."""

from __future__ import annotations

from pathlib import Path

from exoframe.experiments.docs_block import read_block, replace_block

#: the run behind the docs' table: one contact lobe and its release (as test_table3_directions_on_the_7dof_loop)
DURATION_S = 2.4
ENGINES = ("pybullet", "mujoco")
BEGIN, END = "<!-- table3:begin (exoframe.experiments.table3.render) -->", "<!-- table3:end -->"


def run_table3(profile, duration_s: float = DURATION_S) -> dict:
    """{engine: run_contact result} on the default table, the profile's passivity setting (on by default)."""
    from exoframe.experiments.contact import run_contact

    return {e: run_contact(profile, duration_s, slave=e) for e in ENGINES}


def _reduction(r: dict, s: str) -> float:
    return 1.0 - r[s]["rms_force_n"] / r["C0"]["rms_force_n"]


def render(results: dict) -> str:
    """The markdown table (and the claims it supports) for ``run_table3``'s results, rounded as printed."""
    lines = ["| config | " + " | ".join(f"{e} 1st touch / sustained / RMS F (N) | {e} free err (mm)" for e in ENGINES)
             + " | faults |", "|---|" + "---|---|" * len(ENGINES) + "---|"]
    for s in ("C0", "C1", "C2", "C3"):
        cells = []
        for e in ENGINES:
            m = results[e][s]
            cells.append(f"{m['first_touch_peak_n']:.1f} / {m['sustained_peak_n']:.1f} / {m['rms_force_n']:.1f}")
            cells.append(f"{m['free_rms_error_m'] * 1e3:.2f}")
        faults = " / ".join(str(results[e][s]["faults"]) for e in ENGINES)
        lines.append(f"| {s} | " + " | ".join(cells) + f" | {faults} |")
    lines.append("")
    for e in ENGINES:
        r = results[e]
        c1, c2, c3 = _reduction(r, "C1"), _reduction(r, "C2"), _reduction(r, "C3")
        fe = {s: r[s]["free_rms_error_m"] for s in ("C0", "C1", "C2", "C3")}
        first = [r[s]["first_touch_peak_n"] for s in ("C0", "C1", "C2", "C3")]
        lines.append(
            f"- **{e}.** RMS force falls by {c1:.0%} (C1), {c2:.0%} (C2) and {c3:.0%} (C3) against C0.\n"
            f"  - *\"C1 brings little contact improvement\"*: "
            f"{'does not hold' if c1 > 0.5 * c2 else 'holds'}; C1 gives {c1 / c2:.0%} of C2's reduction.\n"
            f"  - *\"C2 lowers the force at a free-space cost\"*: "
            f"{'holds' if c2 > 0.2 and fe['C2'] > 1.3 * fe['C0'] else 'does not hold'}; its free-space error is "
            f"{fe['C2'] / fe['C0']:.1f} x C0's.\n"
            f"  - *\"C3 keeps the force reduction near C0's free-space error\"*: "
            f"{'holds' if c3 > 0.8 * c2 and fe['C3'] < 0.6 * fe['C2'] else 'does not hold'}; its free-space "
            f"error is {fe['C3'] / fe['C0']:.1f} x C0's.\n"
            f"  - *\"a lower impact peak\"*: "
            f"{'does not hold' if min(first[1:]) > 0.9 * first[0] else 'holds'}; the first touches are "
            f"{' / '.join(f'{x:.1f}' for x in first)} N. The impact is over before any feedback acts.")
    return "\n".join(lines)


def docs_table(path: Path) -> str:
    """The text between the markers in ``path`` (docs/control.md)."""
    return read_block(path, BEGIN, END)


def write_docs_table(path: Path, results: dict) -> None:
    """Replace the text between the markers in ``path`` with :func:`render` of ``results``."""
    replace_block(path, BEGIN, END, render(results))


if __name__ == "__main__":  # regenerate docs/control.md's table: python -m exoframe.experiments.table3
    from exoframe.profile import load_profile

    doc = Path(__file__).resolve().parents[2] / "docs" / "control.md"
    write_docs_table(doc, run_table3(load_profile("profiles/demo.toml")))
    print(f"wrote the Table 3 block of {doc}")
