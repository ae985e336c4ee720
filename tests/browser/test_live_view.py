"""``exoframe run --view``: a short real-clock session shown in headless chromium; the page's e-stop ends it
e-stopped with source ``view``."""

from __future__ import annotations

import json
import signal
import time

import imageio.v3 as iio
import numpy as np
from view_tools import differing_fraction, finish, project, start_exoframe

from exoframe.view.scene import CAMERA_LOOK_AT_M, CAMERA_POSITION_M, EXO_BASE_IN_VIEW_M

#: scene points where the robots stand, m: the Panda's column (base to shoulder) and the exo's upper arm
SLAVE_POINT_M = (0.0, 0.0, 0.33)
EXO_POINT_M = (EXO_BASE_IN_VIEW_M[0], EXO_BASE_IN_VIEW_M[1], EXO_BASE_IN_VIEW_M[2] - 0.12)
#: empty sky well above both robots
SKY_POINT_M = (0.0, -0.4, 1.25)
WINDOW_PX = 30


def scene_tree_top_names(page) -> set[str]:
    """The top-level node names of viser's scene tree panel (in its configuration panel)."""
    page.locator("svg.tabler-icon-adjustments").first.click()
    page.get_by_text("Scene tree").wait_for()
    page.locator("[aria-label^='Edit props for /slave']").first.wait_for()
    names = set(page.eval_on_selector_all("[aria-label^='Edit props for ']",
                                          "els => els.map(e => e.getAttribute('aria-label').slice(15))"))
    page.locator("svg.tabler-icon-arrow-back").first.click()  # back to the panels
    return names


def check_robots_drawn(img: np.ndarray, what: str, right_limit: float = 1.0) -> None:
    h, w = img.shape[:2]
    bg = img[WINDOW_PX // 2, w // 2, :3]  # the sky at the top middle
    (us, vs), (ue, ve), sky = project([SLAVE_POINT_M, EXO_POINT_M, SKY_POINT_M], CAMERA_POSITION_M,
                                      CAMERA_LOOK_AT_M, w, h)
    for (u, v) in ((us, vs), (ue, ve), sky):
        assert 0 < u < right_limit * w and 0 < v < h, f"{what}: a checked point lies outside the picture"
    assert differing_fraction(img, sky, WINDOW_PX, bg) < 0.02, f"{what}: the sky is not plain background"
    slave = differing_fraction(img, (us, vs), WINDOW_PX, bg)
    exo = differing_fraction(img, (ue, ve), WINDOW_PX, bg)
    assert slave > 0.3, f"{what}: where the slave stands only {slave:.0%} of the pixels differ from the background"
    assert exo > 0.15, f"{what}: where the exo stands only {exo:.0%} of the pixels differ from the background"


def test_live_view_shows_the_session_and_its_estop_stops_it(browser_page, tmp_path):
    out = tmp_path / "run"
    proc, url = start_exoframe(["run", "--profile", "profiles/demo.toml", "--clock", "real", "--rate", "250",
                                "--duration", "900", "--scene", "wall", "--view", "0", "--quiet",
                                "--out", str(out)])
    try:
        page = browser_page
        page.goto(url)
        page.get_by_text("tick compute").wait_for()  # the scene and the first live status arrived
        time.sleep(1.5)  # a few frames drawn
        shot = iio.imread(page.screenshot(), extension=".png")
        # the panels sit on the right of the page: the robots must stand left of them
        check_robots_drawn(shot, "page screenshot", right_limit=0.68)

        page.get_by_role("button", name="E-STOP").click()
        page.get_by_text("E-STOPPED (view)").first.wait_for()
        # the scene tree the page holds (its top level: expanding the robots' 20-level chains row by row
        # takes minutes in a software-rendered page; tests/unit/test_view_scene.py checks their links)
        names = scene_tree_top_names(page)
        for node in ("/exo", "/slave", "/target", "/wrench", "/obstacles"):
            assert node in names, f"{node} missing from the scene tree: {sorted(names)}"
    finally:
        code, log = finish(proc, signal.SIGINT)  # the operator ends the e-stopped session (Ctrl-C)
    assert code == 130, log  # stopped early, by the signal
    summary = json.loads((out / "summary.json").read_text())
    assert summary["estop"] == {"active": True, "source": "view"}, summary["estop"]
    assert any(f["source"] == "estop:view" and f["code"] == "estop" for f in summary["faults"]), summary["faults"]
    # the view's last picture went with the report
    assert (out / "view.png").exists(), log
    render = iio.imread(out / "view.png")
    check_robots_drawn(render, "view.png")
