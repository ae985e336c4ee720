"""A networked station's report: ``report.md`` and the plots of its own side, as an in-process run writes them.

The slave station has the targets and the robot's path (``tracking.png``); the master station the
exoskeleton's joints and torques against its envelope (``master.png``). Each report states its role.
"""

from __future__ import annotations

from pathlib import Path


def write_station_report(out_dir: str | Path, summary: dict, trace, role: str, master_station=None) -> list[str]:
    """Write this station's plot and ``report.md`` into ``out_dir``; returns the plot file names (an empty
    trace gets the report alone). ``summary`` gains its ``files`` table."""
    from exoframe.runtime.report import plot_master, plot_tracking, write_report_md

    out = Path(out_dir)
    plots: list[str] = []
    if trace is not None and trace.n:
        title = f"{summary['profile']}: {role} station ({', '.join(summary['plugins'].values())})"
        if role == "slave":
            plot_tracking(trace, out / "tracking.png", title=title)
            plots.append("tracking.png")
        elif master_station is not None:
            plot_master(trace, out / "master.png", master_station.envelope.tau_max_nm, title=title)
            plots.append("master.png")
    write_report_md(summary, out / "report.md", plots)
    summary["files"] = {"trace": "trace.csv", "report": "report.md", **({"plot": plots[0]} if plots else {})}
    return plots
