"""Fig. 10a (rheostat calibration: fit and residuals) and Fig. 10b (repeatability over wearings)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from exoframe.calibration.repeatability import RepeatabilityResult
from exoframe.calibration.rheostat import PAPER_ONE_MINUS_R2, PAPER_SSR_MM2, RheostatFit
from exoframe.runtime.plotting import pyplot, save_figure


def plot_calibration(fit: RheostatFit, voltage_v, length_mm, path, segment: str = "") -> Path:
    """Points and the fitted line (top), residuals (bottom); written to ``path`` (png/pdf/svg)."""
    plt = pyplot()
    v, L = np.asarray(voltage_v, float), np.asarray(length_mm, float)
    fig, (ax, axr) = plt.subplots(2, 1, figsize=(6, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    vv = np.linspace(v.min(), v.max(), 50)
    ax.plot(v, L, "o", ms=4, label="measured")
    ax.plot(vv, fit.length_mm(vv), "-", label=f"L = {fit.slope_mm_per_v:.4f} V + {fit.intercept_mm:.3f}")
    ax.set_ylabel("length L (mm)")
    ax.set_title(f"Sliding-rheostat calibration {segment}\n1-R² = {1 - fit.r2:.2e}, SSR = {fit.ssr_mm2:.2e} mm², "
                 f"n = {fit.n} (paper: 1-R² < {PAPER_ONE_MINUS_R2:g}, SSR < {PAPER_SSR_MM2:g} mm²)", fontsize=9)
    ax.legend()
    ax.grid(alpha=0.3)
    axr.axhline(0, color="k", lw=0.8)
    axr.plot(v, (L - fit.length_mm(v)) * 1000.0, "o-", ms=3)
    axr.set_xlabel("rheostat voltage V (V)")
    axr.set_ylabel("residual (µm)")
    axr.grid(alpha=0.3)
    return save_figure(fig, path, dpi=120)


def plot_repeatability(result: RepeatabilityResult, path) -> Path:
    """dL_i per wearing and segment with the +-bound band."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    for s in result.segments:
        n = np.arange(1, len(s.deviations_mm) + 1)
        ax.plot(n, s.deviations_mm, "o-", label=f"{s.segment} (mean {s.mean_mm:+.2f}, std {s.std_mm:.2f}, "
                                                  f"max |dL| {s.max_abs_mm:.2f} mm)")
    ax.axhspan(-result.bound_mm, result.bound_mm, color="g", alpha=0.08, label=f"±{result.bound_mm:g} mm")
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xlabel("wearing i")
    ax.set_ylabel("ΔL_i = L_i − L_ref (mm)")
    ax.set_title("Arm-length repeatability over repeated wearings")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return save_figure(fig, path, dpi=120)
