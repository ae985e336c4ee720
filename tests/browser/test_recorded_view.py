"""``exoframe view FILE.mcap``: a 2 s sim-clock recording shown in headless chromium; moving the time slider
moves the slave robot and the time readout."""

from __future__ import annotations

import signal
import subprocess
import sys

import imageio.v3 as iio
import numpy as np
import pandas as pd
from view_tools import ROOT, finish, project, start_exoframe

from exoframe.view.scene import CAMERA_LOOK_AT_M, CAMERA_POSITION_M

#: empty sky well above both robots
SKY_POINT_M = (0.0, -0.4, 1.25)
WINDOW_PX = 30


def _shot(page) -> np.ndarray:
    return iio.imread(page.screenshot(), extension=".png")[..., :3]


def test_recorded_view_slider_moves_the_slave(browser_page, tmp_path):
    out = tmp_path / "rec"
    rec = subprocess.run([sys.executable, "-m", "exoframe.cli.main", "run", "--profile", "profiles/demo.toml",
                          "--clock", "sim", "--duration", "2", "--scene", "wall", "--quiet", "--out", str(out)],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert rec.returncode == 0, rec.stdout + rec.stderr
    trace = pd.read_csv(out / "trace.csv")
    first, last = trace.iloc[0], trace.iloc[-1]
    ee_first = (first["ee_r_x"], first["ee_r_y"], first["ee_r_z"])  # slave base frame = the view's world
    ee_last = (last["ee_r_x"], last["ee_r_y"], last["ee_r_z"])
    moved_m = float(np.linalg.norm(np.subtract(ee_last, ee_first)))
    assert moved_m > 0.03, f"the recorded slave end-effector moved only {moved_m * 1e3:.1f} mm"

    proc, url = start_exoframe(["view", str(out / "run.mcap"), "--port", "0"])
    try:
        page = browser_page
        page.goto(url)
        page.get_by_text(f"t = {first['t_s']:.2f} s").wait_for()  # the first tick's status arrived
        page.wait_for_timeout(1500)  # the meshes drawn
        before = _shot(page)
        slider = page.get_by_role("slider").first
        slider.focus()
        slider.press("End")  # the slider to the recording's end
        page.get_by_text(f"t = {last['t_s']:.2f} s").wait_for()  # the time readout follows
        page.wait_for_timeout(1500)
        after = _shot(page)
    finally:
        code, log = finish(proc, signal.SIGINT)
    assert code == 130, log
    h, w = before.shape[:2]
    pts = project([ee_first, ee_last, SKY_POINT_M], CAMERA_POSITION_M, CAMERA_LOOK_AT_M, w, h)
    for u, v in pts:
        assert 0 < u < 0.68 * w and 0 < v < h, "a checked point lies outside the scene's part of the page"
    # where the end-effector stood and where it went, the picture changed; the empty sky did not
    for name, p in (("start", pts[0]), ("end", pts[1])):
        changed = _changed(before, after, p)
        assert changed > 0.1, f"at the slave's {name} position only {changed:.0%} of the pixels changed"
    assert _changed(before, after, pts[2]) < 0.01, "the sky changed: the pictures are not comparable"


def _changed(a: np.ndarray, b: np.ndarray, centre_px, tol: int = 40) -> float:
    """Fraction of the pixels around ``centre_px`` that differ between pictures ``a`` and ``b``."""
    u, v = int(round(centre_px[0])), int(round(centre_px[1]))
    wa = a[max(0, v - WINDOW_PX):v + WINDOW_PX, max(0, u - WINDOW_PX):u + WINDOW_PX].astype(int)
    wb = b[max(0, v - WINDOW_PX):v + WINDOW_PX, max(0, u - WINDOW_PX):u + WINDOW_PX].astype(int)
    return float((np.abs(wa - wb).max(axis=-1) > tol).mean())
