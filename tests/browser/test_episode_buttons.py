"""``exoframe run --episodes N --view``: the page's episode buttons drive the record loop (end the episode, end
the reset, stop collecting), as the keys do."""

from __future__ import annotations

import json

from view_tools import finish, start_exoframe


def test_episode_buttons_end_episodes_and_stop_the_collection(browser_page, tmp_path):
    out = tmp_path / "run"
    proc, url = start_exoframe(["run", "--profile", "profiles/demo.toml", "--clock", "real", "--rate", "250",
                                "--task", "wipe the table", "--episodes", "3", "--episode-s", "60",
                                "--reset-s", "60", "--view", "0", "--quiet", "--out", str(out)])
    try:
        page = browser_page
        page.goto(url)
        page.get_by_text("tick compute").wait_for()
        for label in ("End episode", "End episode", "Stop collecting"):  # episode 0, its reset, episode 1
            page.get_by_role("button", name=label).click()
            page.wait_for_timeout(1000)
        code, log = finish(proc, timeout_s=60.0)  # the stop ends the session by itself
    finally:
        if proc.poll() is None:
            finish(proc, 2)
    assert code == 130, log  # stopped by the operator before its 3 episodes
    eps = json.loads((out / "summary.json").read_text())["episodes"]
    assert [(k["episode_index"], k["reason"]) for k in eps["kept"]] == [(0, "key"), (1, "stop")], eps
    # the reason "key" says the button ended episode 0 (the clock's end says "time"); the reset after it, planned
    # for 60 s, was ended by the button too
    assert eps["kept"][1]["start_s"] - eps["kept"][0]["end_s"] < 60.0 - 0.1, eps
