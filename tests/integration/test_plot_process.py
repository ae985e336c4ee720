"""The report's plots drawn in the side process (exoframe.runtime.plot_process): the same pictures as drawn in
the loop's process, and drawn there when the side process is gone."""

import json
from pathlib import Path

import numpy as np
from matplotlib.image import imread

from exoframe.profile import load_profile
from exoframe.runtime import RunOptions, build_session
from exoframe.runtime.plot_process import PlotProcess

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "profiles" / "demo.toml"


def _ran(tmp_path, name):
    s = build_session(load_profile(DEMO), RunOptions(duration_s=0.4, rate_hz=250.0, out_dir=str(tmp_path / name)))
    s.run()
    return s


def test_side_process_draws_the_same_plots(tmp_path):
    s = _ran(tmp_path, "side")
    plots = PlotProcess()
    drawn_here = []
    s._plot = lambda name, path: drawn_here.append(name)  # a plot the side process did not draw lands here
    try:
        summary = s.write_outputs(tmp_path / "side", plots=plots)
    finally:
        plots.close()
        del s._plot
    assert summary["recording_failed"] == []
    assert drawn_here == []  # both drawn by the side process (each in its own process: plot_process._draw_both)
    assert plots._proc.returncode == 0  # the child drew both and exited
    here = tmp_path / "here"
    here.mkdir()
    for name in ("tracking.png", "master.png"):
        s._plot(name, here / name)  # the same rows drawn in this process
        a, b = imread(tmp_path / "side" / name), imread(here / name)
        assert a.shape == b.shape and a.shape[0] > 300
        assert np.array_equal(a, b), name
    assert "tracking.png" in (tmp_path / "side" / "report.md").read_text()


def test_plots_are_drawn_here_when_the_side_process_is_gone(tmp_path):
    s = _ran(tmp_path, "gone")
    plots = PlotProcess()
    plots._proc.kill()
    plots._proc.wait()
    try:
        summary = s.write_outputs(tmp_path / "gone", plots=plots)
    finally:
        plots.close()
    assert summary["recording_failed"] == []
    for name in ("tracking.png", "master.png"):
        assert imread(tmp_path / "gone" / name).shape[0] > 300
    assert json.loads((tmp_path / "gone" / "summary.json").read_text())["files"]["plot"] == "tracking.png"


def test_a_plot_whose_forked_copy_died_is_drawn_here(tmp_path, monkeypatch):
    """The side process draws master.png in a forked copy: a copy that dies before its result leaves that plot
    to the loop's process; the other plot is still the side process's."""
    from exoframe.runtime import plot_process

    job = {"tracking": str(tmp_path / "tracking.png"), "master": str(tmp_path / "master.png")}

    def draw(report, box, job, key):
        if key == "master":
            import os

            os._exit(3)  # the copy dies
        return {job[key]: None}

    monkeypatch.setattr(plot_process, "_draw", draw)
    res = plot_process._draw_both(None, {}, job)
    assert res == {job["tracking"]: None}
