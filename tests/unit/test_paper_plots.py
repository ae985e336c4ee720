"""Issue 31: the plots a lab puts in a paper, rendered and checked programmatically: no two text boxes of
different panels overlap and no text leaves the figure (matplotlib's window extents after layout), legends
name what they show (contact.png: each strategy; master.png: each joint's own bound), and the recorded view
draws every recorded tick, not a ramp between slider positions."""

import itertools
from pathlib import Path

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

ROOT = Path(__file__).resolve().parents[2]


def layout_problems(fig) -> list[str]:
    """Text boxes of different panels (or a panel and a figure title) that overlap, and texts outside the
    figure, after the figure's layout: one line each."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    fb = fig.bbox
    owned = []  # (owner, text, bbox)
    for k, ax in enumerate(fig.axes):
        if ax.name == "3d":  # its texts are placed by its projection at draw time: the panel's box as a whole
            owned.append((k, ax.title, ax.get_tightbbox(r)))
            continue
        texts = [ax.title, ax._left_title, ax._right_title, *ax.texts]
        for axis in [a for a in (getattr(ax, "xaxis", None), getattr(ax, "yaxis", None),
                                 getattr(ax, "zaxis", None)) if a is not None]:
            texts.append(axis.label)
            for tick in axis._update_ticks():  # the ticks drawn (inside the view), not every Tick object
                texts += [tick.label1, tick.label2]
            texts.append(axis.offsetText)
        leg = ax.get_legend()
        if leg is not None:
            texts += [*leg.get_texts(), leg.get_title()]
        for t in texts:
            if t.get_visible() and t.get_text().strip():
                owned.append((k, t, t.get_window_extent(r)))
    for t in fig.texts + ([fig._suptitle] if fig._suptitle is not None else []):
        if t.get_visible() and t.get_text().strip():
            owned.append((-1, t, t.get_window_extent(r)))
    out = []
    for _, t, b in owned:
        if b.x0 < fb.x0 - 1 or b.y0 < fb.y0 - 1 or b.x1 > fb.x1 + 1 or b.y1 > fb.y1 + 1:
            out.append(f"outside the figure: {t.get_text()!r}")
    for (ka, ta, ba), (kb, tb, bb) in itertools.combinations(owned, 2):
        if ka != kb and ba.overlaps(bb) and ba.width > 0 and bb.width > 0:
            ov_w = min(ba.x1, bb.x1) - max(ba.x0, bb.x0)
            ov_h = min(ba.y1, bb.y1) - max(ba.y0, bb.y0)
            if ov_w > 1 and ov_h > 1:
                out.append(f"overlap: {ta.get_text()!r} and {tb.get_text()!r}")
    return out


@pytest.fixture
def captured(monkeypatch):
    """Every figure save_figure writes, checked (layout problems) and its legend texts kept, by file name."""
    from exoframe.runtime import plotting, report

    found = {}
    orig = plotting.save_figure

    def check_then_save(fig, path, dpi, layout=True):
        if layout:
            fig.tight_layout()
        legends = [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]
        found[Path(path).name] = {"problems": layout_problems(fig), "legends": legends,
                                  "lines": [ln for ax in fig.axes for ln in ax.get_lines()], "axes": fig.axes}
        return orig(fig, path, dpi, layout=False)

    monkeypatch.setattr(plotting, "save_figure", check_then_save)
    monkeypatch.setattr(report, "save_figure", check_then_save)
    return found


def _contact_series(labels):
    t = np.linspace(0.0, 6.0, 3000)
    out = {}
    for k, label in enumerate(labels):
        z = 0.465 + 0.0092 + 0.03 * np.clip(np.sin(2 * np.pi * t / 3.0), 0.0, None)
        f = np.where(z < 0.4743, 12.0 + k, 0.0)
        slave = np.stack([0.3 + 0 * t, 0.1 * np.sin(2 * np.pi * t / 3.0), z], axis=1)
        out[label] = {"t_s": t, "force_n": f, "slave_m": slave, "target_m": slave - [0, 0, 0.004]}
    return out


def test_contact_png_names_each_strategy_and_explains_the_gap(captured, tmp_path):
    from exoframe.experiments.contact import CONFIGS, plot

    configs = {**CONFIGS, "my-strategy": "my-strategy"}
    plot(_contact_series(list(configs)), tmp_path, None, configs)
    got = captured["contact.png"]
    assert got["problems"] == [], got["problems"]
    legends = got["legends"]
    for want in ("C0 no feedback", "C1 force reflection", "C2 force reflection + virtual compliance",
                 "C3 force reflection + compliance, force-triggered blend", "my-strategy"):
        assert want in legends, legends
    # the dashed line: the end-effector frame's height while touching, measured from the data (9.2 mm here)
    assert any("9.2 mm" in s and "fingers" in s for s in legends), legends


def test_figure8_png_z_label_clears_the_middle_panel(captured, tmp_path):
    from exoframe.experiments.figure8 import plot

    t = np.linspace(0, 10, 5000)
    tg = np.stack([0.4 + 0.05 * np.sin(t), 0.1 * np.sin(2 * t), 0.5 + 0.02 * np.cos(t)], axis=1)
    series = {"t": t, "target": tg, "slave": tg + 1e-4, "err": np.full(len(t), 0.1e-3), "direct_err": None}
    metrics = {"mapping": "scaled-pose", "slave": "pybullet", "tracking_rms_m": 1e-4, "tracking_max_m": 2e-4,
               "lag_ms": 4.0, "end_to_end": {"tracking_rms_m": 2e-4, "lag_ms": 6.0}}
    plot(series, metrics, tmp_path / "figure8_scaled-pose.png")
    assert captured["figure8_scaled-pose.png"]["problems"] == [], captured["figure8_scaled-pose.png"]["problems"]


def test_tracking_and_master_png_lay_out_and_bound_each_joint(captured, tmp_path):
    from exoframe.profile import load_profile
    from exoframe.runtime import RunOptions, build_session
    from exoframe.runtime.report import plot_master, plot_tracking

    s = build_session(load_profile(str(ROOT / "profiles/demo.toml")), RunOptions(duration_s=1.2, clock="sim"))
    s.run()
    tau = s.master.envelope.tau_max_nm
    plot_tracking(s.trace, tmp_path / "tracking.png", title="demo")
    plot_master(s.trace, tmp_path / "master.png", tau, title="demo")
    assert captured["tracking.png"]["problems"] == []
    m = captured["master.png"]
    assert m["problems"] == []
    joints = [c[6:] for c in s.trace.columns if c.startswith("tau_h_")]
    for name, bound in zip(joints, tau):  # each joint's legend entry carries its own bound
        assert f"{name} (bound {float(bound):.1f} N m)" in m["legends"]
    # drawn against its own bound: a joint's line is its torque over its bound (the bound is at +-1)
    rows, idx = s.trace.rows(), s.trace.index
    line = next(ln for ln in m["lines"] if ln.get_label().startswith(joints[0] + " (bound"))
    y = np.asarray(line.get_ydata())
    assert np.nanmax(np.abs(y)) == pytest.approx(np.nanmax(np.abs(rows[:, idx[f"tau_h_{joints[0]}"]])) / tau[0])


def test_decimation_keeps_every_pixel_columns_extremes():
    from exoframe.runtime.report import decimated

    rng = np.random.default_rng(3)
    t = np.linspace(0, 60, 30000)
    y = np.cumsum(rng.normal(size=t.size))
    td, yd = decimated(t, y, columns=500)
    assert len(td) <= 1000 and np.all(np.diff(td) >= 0)
    edges = np.linspace(0, t.size, 501).astype(int)
    for a, b in zip(edges[:-1], edges[1:]):  # each column's min and max survive
        inside = (td >= t[a]) & (td <= t[b - 1])
        assert yd[inside].max() == y[a:b].max() and yd[inside].min() == y[a:b].min()


def test_recorded_view_plots_every_tick_not_a_ramp():
    from exoframe.view.playback import RecordedRun

    n = 1000
    t = np.arange(n) * 0.002
    force = np.where((t > 0.5) & (t < 0.6), 20.0, 0.0)  # a 100 ms push
    wrench = np.zeros((n, 6))
    wrench[:, 2] = force
    pose = np.zeros((n, 7))
    pose[:, 6] = 1.0
    run = RecordedRun.__new__(RecordedRun)
    run.t_s, run.wrench_n, run.ee_r_m, run.target_m = t, wrench, pose, pose
    # slider positions 0.4 s and 0.8 s visited: the window shows the push itself, every tick of it
    ts, fs, es = run.plot_window(int(0.8 / 0.002), window_s=10.0)
    assert len(ts) == int(0.8 / 0.002) + 1
    np.testing.assert_array_equal(fs, force[: len(ts)])
    assert fs.max() == 20.0 and (fs[(ts > 0.6) & (ts < 0.8)] == 0).all()
