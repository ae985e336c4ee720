"""Headless matplotlib for every plot exoframe writes (reports, experiments, calibration)."""

from __future__ import annotations

from pathlib import Path


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (never needs a display); imported on first use only."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: str | Path, dpi: int, layout: bool = True) -> Path:
    """Lay out ``fig`` (``layout``: tight_layout; False: the figure's own spacing, for 3-D axes, which
    tight_layout does not measure), write it to ``path`` (png/pdf/svg by suffix; parent folders created),
    close it."""
    if layout:
        fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return path
