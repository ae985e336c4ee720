"""Plots of a session: master target vs slave end-effector path, per-axis, and tracking error over time."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from exoframe.runtime.plotting import pyplot, save_figure
from exoframe.tick_time import format_tick_time

#: points per line kept per pixel column at most (a min and a max): more are drawn on the same pixels
_PER_COLUMN = 2
#: pixel columns a time plot spans at most (a third of a 15 in figure at 100 dpi)
PLOT_COLUMNS = 500


def decimated(t: np.ndarray, y: np.ndarray, columns: int = PLOT_COLUMNS) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` cut to what ``columns`` pixel columns can show: each column's samples become their minimum
    and maximum, in time order (the drawn envelope is the same; NaN gaps are kept as gaps). Short series are
    returned as they are."""
    n = len(t)
    if n <= _PER_COLUMN * columns:
        return t, y
    per = -(-n // columns)  # samples per column (the last one shorter)
    pad = per * columns - n
    yy = np.concatenate([np.asarray(y, dtype=float), np.full(pad, np.nan)]).reshape(columns, per)
    finite = np.isfinite(yy)
    lo = np.argmin(np.where(finite, yy, np.inf), axis=1)
    hi = np.argmax(np.where(finite, yy, -np.inf), axis=1)
    base = np.arange(columns) * per
    keep = np.sort(np.concatenate([base + lo, base + hi]))  # an all-NaN column keeps its first (NaN) sample
    keep = np.unique(keep[keep < n])
    return t[keep], y[keep]


def plot_tracking(rec, path: str | Path, title: str = "") -> Path:
    """Three panels: path in the plane of largest motion, per-axis position, tracking error (mm) vs time."""
    plt = pyplot()
    rows = rec.rows()
    idx = rec.index
    t = rows[:, idx["t_s"]]
    tgt = rows[:, idx["target_x"]: idx["target_x"] + 3]
    ee = rows[:, idx["ee_r_x"]: idx["ee_r_x"] + 3]
    engaged = rows[:, idx["engaged"]] > 0.5
    err_mm = np.linalg.norm(ee - tgt, axis=1) * 1e3
    err_mm[~engaged] = np.nan
    span = np.nanmax(tgt[engaged], axis=0) - np.nanmin(tgt[engaged], axis=0) if engaged.any() else np.ones(3)
    a, b = np.argsort(span)[::-1][:2]
    names = "xyz"
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    ax = axes[0]
    step = max(1, int(engaged.sum()) // (4 * PLOT_COLUMNS))  # a path: every k-th point (sub-pixel steps)
    ax.plot(tgt[engaged, a][::step], tgt[engaged, b][::step], label="scaled master target", lw=2, alpha=0.6)
    ax.plot(ee[engaged, a][::step], ee[engaged, b][::step], "--", label="slave end-effector", lw=1)
    ax.set_xlabel(f"{names[a]} (m)")
    ax.set_ylabel(f"{names[b]} (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title("path (slave base frame)")
    ax = axes[1]
    for k in range(3):
        ax.plot(*decimated(t, tgt[:, k]), lw=2, alpha=0.5, label=f"target {names[k]}")
        ax.plot(*decimated(t, ee[:, k]), "--", lw=1, label=f"slave {names[k]}")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("position (m)")
    ax.legend(fontsize=7, ncol=3, loc="upper left")
    ax.set_title("per axis")
    ax = axes[2]
    ax.plot(*decimated(t, err_mm), lw=1)
    fault = rows[:, idx["fault"]] > 0.5
    if fault.any():
        ax.axvline(t[np.argmax(fault)], color="r", ls=":", label="first fault")
        ax.legend(loc="upper left")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("|slave - target| (mm)")
    ax.set_title("tracking error")
    if title:
        fig.suptitle(title)
    # fixed margins (checked by tests/unit/test_paper_plots.py): tight_layout would draw every text once more
    fig.subplots_adjust(left=0.055, right=0.99, bottom=0.12, top=0.86 if title else 0.91, wspace=0.3)
    return save_figure(fig, path, dpi=100, layout=False)


def plot_master(rec, path: str | Path, tau_max_nm=None, title: str = "") -> Path:
    """Master joint angles (deg) and the torque written to each joint (N m) with the envelope bound."""
    plt = pyplot()
    rows = rec.rows()
    idx = rec.index
    t = rows[:, idx["t_s"]]
    qn = [c for c in rec.columns if c.startswith("q_h_")]
    tn = [c for c in rec.columns if c.startswith("tau_h_")]
    fig, axes = plt.subplots(1, 2, figsize=(14, 4.8))
    for c in qn:
        axes[0].plot(*decimated(t, np.degrees(rows[:, idx[c]])), lw=1, label=c[4:])
    axes[0].set_xlabel("t (s)")
    axes[0].set_ylabel("joint angle (deg)")
    axes[0].set_title("exoskeleton joints")
    axes[0].legend(fontsize=7, ncol=2, loc="upper left")
    if tau_max_nm is not None:
        # each joint's torque over its own envelope bound: every bound is the same pair of lines at +-1, so no
        # bound can be read against the wrong joint; the legend gives each joint's bound in N m
        for k, c in enumerate(tn):
            axes[1].plot(*decimated(t, rows[:, idx[c]] / float(tau_max_nm[k])), lw=1,
                         label=f"{c[6:]} (bound {float(tau_max_nm[k]):.1f} N m)")
        for y in (1.0, -1.0):
            axes[1].axhline(y, color="k", ls=":", lw=0.9)
        axes[1].set_ylabel("torque / joint's envelope bound (dotted: +-1)")
        axes[1].set_ylim(-1.25, 1.25)
    else:
        for c in tn:
            axes[1].plot(*decimated(t, rows[:, idx[c]]), lw=1, label=c[6:])
        axes[1].set_ylabel("torque written (N m)")
    axes[1].set_xlabel("t (s)")
    axes[1].set_title("master torque (gravity compensation + feedback)")
    axes[1].legend(fontsize=7, ncol=2, loc="lower left")
    if title:
        fig.suptitle(title)
    fig.subplots_adjust(left=0.05, right=0.99, bottom=0.12, top=0.86 if title else 0.91, wspace=0.2)
    return save_figure(fig, path, dpi=100, layout=False)


def placement_line(summary: dict) -> str:
    """The report's line on the loop thread's CPU placement, locked memory and the collector."""
    pl = summary.get("placement") or {}
    cpus = (f"loop on CPU {pl['loop_cpu']}, side processes on {pl.get('side_cpus')}" if pl.get("loop_cpu") is not None
            else "loop not placed" + (f" ({pl['why']})" if pl.get("why") else ""))
    return (f"- placement: {cpus}; memory locked: {'yes' if pl.get('mlock') else 'no'}; collector frozen during the "
            f"loop: {'yes' if pl.get('gc_frozen') else 'no'}")


def write_report_md(summary: dict, path: str | Path, plots: list[str]) -> Path:
    """A one-page Markdown report: the run's key numbers and its plots (written atomically)."""
    # imported here: the plot process (exoframe.runtime.plot_process) imports this module for its plots only,
    # and outputs' import of exoframe.profile (the typed profile's pydantic models) cost it ~0.16 s of CPU
    from exoframe.runtime.outputs import write_text_atomic

    tc = summary["tick_compute_us"]
    pl = {k: summary["plugins"].get(k, "(the other station's)") for k in ("master", "slave", "mapping", "feedback")}
    role = f" ({summary['role']} station)" if summary.get("role") else ""  # one station of a networked run
    lines = [f"# exoframe run: {summary['profile']}{role}", "",
             f"- plugins: master `{pl['master']}`, slave `{pl['slave']}`, "
             f"mapping `{pl['mapping']}`, feedback `{pl['feedback']}`",
             f"- {summary['ticks']} ticks at {summary['rate_hz']:g} Hz ({summary['clock']} clock), "
             f"wall time {summary['wall_time_s']:.2f} s",
             f"- tick compute ({summary.get('tick_compute_basis', 'wall')} time, excluding the simulated world) "
             f"p50 {tc['p50']:.0f} us, p99 {tc['p99']:.0f} us, "
             f"max {tc['max']:.0f} us; deadline misses {summary['deadline_misses']}"]
    if summary.get("tracking_rms_m") is not None:
        lines.append(f"- slave tracking of the scaled master target: RMS {summary['tracking_rms_m'] * 1e3:.3f} mm, "
                     f"max {summary['tracking_max_m'] * 1e3:.3f} mm")
    e2e = summary.get("end_to_end") or {}
    if e2e.get("tracking_rms_m") is not None:
        lag = e2e.get("lag_ms")
        lines.append(f"- end to end (slave end-effector vs the scaled master pose at the same instant): RMS "
                     f"{e2e['tracking_rms_m'] * 1e3:.3f} mm, max {e2e['tracking_max_m'] * 1e3:.3f} mm, lag "
                     + (f"{lag:.1f} ms" if lag is not None else "n/a")
                     + (f" (after the master's command filter, whose lag {e2e['command_filter_lag_ms']:.2f} ms "
                        "comes before it)" if e2e.get("command_filter_lag_ms") else ""))
    rt = summary.get("haptic_round_trip_ms") or {}
    if rt.get("p50") is not None:
        lines.append(f"- haptic round trip (master sample to the torque computed from its answer): p50 "
                     f"{rt['p50']:.2f} ms, p99 {rt['p99']:.2f} ms over {rt['count']} reports")
    c = summary.get("contact")
    if c:
        lines.append(f"- contact: peak {c['peak_force_n']:.1f} N, RMS {c['rms_force_n']:.1f} N over "
                     f"{c['contact_ticks']} ticks (first touch {c['first_touch_peak_n']:.1f} N)")
    felt = summary.get("operator_feel")
    if felt and felt.get("contact_ticks"):
        lines.append(f"- the operator felt (F_ref = lambda_f F_ext, eq. 7, reflected by feedback "
                     f"{summary.get('plugins', {}).get('feedback', '?')}): peak "
                     f"{felt['f_ref_peak_n']:.1f} N, RMS {felt['f_ref_rms_n']:.1f} N in contact; blend weight alpha "
                     f"down to {felt['alpha_min']:.2f}")
    lines.append(placement_line(summary))
    lines.append(f"- faults: {len(summary['faults'])}" + "".join(
        f"\n  - t={format_tick_time(f['t_s'], summary.get('rate_hz'))} s {f['station']} {f['source']} `{f['code']}`: "
        f"{f['message']}"
        for f in summary["faults"][:10]))
    lines += ["", "Per-tick trace: `trace.csv` (columns documented in the README); numbers: `summary.json`.", ""]
    lines += [f"![{p}]({p})" for p in plots]
    return write_text_atomic(path, "\n".join(lines) + "\n")
