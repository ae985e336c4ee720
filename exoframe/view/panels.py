"""The page's panels: engaged/clutch state, faults and the e-stop, alpha, |F_ext|, tick timing, scrolling
plots of the contact force and the tracking error, and the e-stop button.

The button is the page's only control: it calls ``on_estop`` (the session's own e-stop path, source
``view``); nothing on the page can change gains, targets or plugins.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from exoframe.view.frame import ViewFrame

#: uPlot padding (top, right, bottom, left), px: room for the top tick's label and the last x tick
PLOT_PADDING_PX = (14, 18, 0, 0)
#: the plots' time window, s
PLOT_WINDOW_S = 10.0
#: the label of the e-stop button (the browser test clicks it by this text)
ESTOP_LABEL = "E-STOP"


def status_markdown(f: ViewFrame) -> str:
    """The status panel's text for frame ``f`` (markdown)."""
    if f.estop_active:
        state = f"**E-STOPPED** (source `{f.estop_source}`)"
    elif f.fault_lines:
        state = "**FAULT**: slave holds"
    elif f.engaged:
        state = "engaged (clutch pressed)" + (", slave holding" if f.holding else "")
    else:
        state = "clutch released: slave holds"
    up, fo = f.arm_lengths_mm
    lines = [f"t = {f.t_s:.2f} s · {state}",
             f"alpha = {f.alpha:.2f} · |F_ext| = {f.force_n:.1f} N · tracking {f.tracking_error_m * 1e3:.1f} mm",
             f"arm lengths {up:.0f} / {fo:.0f} mm (upper arm / forearm)"]
    wm, ws = f.passivity_w_j
    if math.isfinite(wm) or math.isfinite(ws):
        lines.append(f"passivity: observed port energy master {wm * 1e3:.1f} mJ · slave {ws * 1e3:.1f} mJ")
    if math.isfinite(f.tick_compute_us):
        lines.append(f"tick compute p50 {f.tick_compute_us:.0f} µs · deadline misses {f.deadline_misses} · "
                     f"ticks {f.ticks}")
    if f.fault_lines:
        lines.append("faults: " + "; ".join(f.fault_lines[:5]))
    return "  \n".join(lines)


class StatusPanels:
    """The status text, the plots and the e-stop button on a viser server's GUI.

    Args:
        server: the ``viser.ViserServer``.
        on_estop: called (from viser's thread) when the page's e-stop button is clicked; None: no button
            (a recording's view).
        rate_hz: how often :meth:`show` is called (sizes the plots' ring buffers).
    """

    def __init__(self, server, on_estop: Callable[[], None] | None, rate_hz: float) -> None:
        from viser import uplot

        gui = server.gui
        gui.configure_theme(show_share_button=False, control_width="medium")
        self.estop_button = None
        if on_estop is not None:
            self.estop_button = gui.add_button(ESTOP_LABEL, color="red", icon=None,
                                               hint="e-stop the session (the same as the space bar)")
            self.estop_button.on_click(lambda _event: on_estop())
        self.status = gui.add_markdown("waiting for the first tick")
        n = max(2, int(round(PLOT_WINDOW_S * rate_hz)))
        self._t = np.full(n, np.nan)
        self._force = np.full(n, np.nan)
        self._err_mm = np.full(n, np.nan)
        self._n = 0
        # x is session seconds, not a date (uPlot's default x scale is time: "1/1/70 12:00am"); the padding
        # leaves room above the top tick's label, which uPlot otherwise clips
        axes = (uplot.Axis(label="t (s)"), uplot.Axis())
        scales = {"x": uplot.Scale(time=False)}
        pad = PLOT_PADDING_PX
        self.force_plot = gui.add_uplot(data=(self._t[:0], self._force[:0]), title="|F_ext|, N",
                                        series=(uplot.Series(label="t, s"),
                                                uplot.Series(label="|F_ext|, N", stroke="red", width=2)),
                                        axes=axes, scales=scales, padding=pad, aspect=2.5)
        self.tracking_plot = gui.add_uplot(data=(self._t[:0], self._err_mm[:0]), title="tracking error, mm",
                                           series=(uplot.Series(label="t, s"),
                                                   uplot.Series(label="error, mm", stroke="blue", width=2)),
                                           axes=axes, scales=scales, padding=pad, aspect=2.5)
        self._last_text = ""

    def show_window(self, t_s: np.ndarray, force_n: np.ndarray, err_mm: np.ndarray) -> None:
        """Draw the plots from recorded samples (a recording's view: every tick of the window before the
        slider, not only the positions the slider visited, which straight lines would join into ramps)."""
        n = self._t.shape[0]
        t, fo, er = (np.asarray(a, dtype=float)[-n:] for a in (t_s, force_n, err_mm))
        k = len(t)
        self._t[:k], self._force[:k], self._err_mm[:k] = t, fo, er
        self._n = k
        self.force_plot.data = (t.copy(), fo.copy())
        self.tracking_plot.data = (t.copy(), er.copy())

    def clear_plots(self) -> None:
        """Empty the plots (a recording's time jumped back)."""
        self._n = 0

    def show(self, f: ViewFrame, plots: bool = True) -> None:
        """Update the status text from ``f``; append it to the plots (``plots``) and redraw them."""
        text = status_markdown(f)
        if text != self._last_text:
            self.status.content = text
            self._last_text = text
        if self.estop_button is not None and f.estop_active and not self.estop_button.disabled:
            self.estop_button.disabled = True
            self.estop_button.label = f"{ESTOP_LABEL}PED ({f.estop_source})"
        if not plots:
            return
        m = self._t.shape[0]
        if self._n == m:  # scroll: drop the oldest sample
            for a in (self._t, self._force, self._err_mm):
                a[:-1] = a[1:]
            self._n -= 1
        k = self._n
        self._t[k], self._force[k], self._err_mm[k] = f.t_s, f.force_n, f.tracking_error_m * 1e3
        self._n += 1
        self.force_plot.data = (self._t[:self._n].copy(), self._force[:self._n].copy())
        self.tracking_plot.data = (self._t[:self._n].copy(), self._err_mm[:self._n].copy())
