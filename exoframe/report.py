"""Plots of a session: master target vs slave end-effector path, per-axis, and tracking error over time."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")  # headless: never needs a display
    import matplotlib.pyplot as plt

    return plt


def plot_tracking(rec, path: str | Path, title: str = "") -> Path:
    """Three panels: path in the plane of largest motion, per-axis position, tracking error (mm) vs time."""
    plt = _plt()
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
    ax.plot(tgt[engaged, a], tgt[engaged, b], label="scaled master target", lw=2, alpha=0.6)
    ax.plot(ee[engaged, a], ee[engaged, b], "--", label="slave end-effector", lw=1)
    ax.set_xlabel(f"{names[a]} (m)")
    ax.set_ylabel(f"{names[b]} (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize=8)
    ax.set_title("path (slave base frame)")
    ax = axes[1]
    for k in range(3):
        ax.plot(t, tgt[:, k], lw=2, alpha=0.5, label=f"target {names[k]}")
        ax.plot(t, ee[:, k], "--", lw=1, label=f"slave {names[k]}")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("position (m)")
    ax.legend(fontsize=7, ncol=2)
    ax.set_title("per axis")
    ax = axes[2]
    ax.plot(t, err_mm, lw=1)
    fault = rows[:, idx["fault"]] > 0.5
    if fault.any():
        ax.axvline(t[np.argmax(fault)], color="r", ls=":", label="first fault")
        ax.legend()
    ax.set_xlabel("t (s)")
    ax.set_ylabel("|slave - target| (mm)")
    ax.set_title("tracking error")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
