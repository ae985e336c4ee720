"""Episodes in one session and their export as a LeRobot dataset (v3.0 layout written with pyarrow).

Two short sim-clock sessions of the demo profile: one through ``exoframe run --episodes`` (3 episodes), one built
in-process whose episode loop is driven by the keys' actions (a re-recorded episode, a re-record from the reset,
an episode ended early), by another operator's profile. The dataset's values are checked against the MCAP read
by the ``mcap`` library's own reader (:class:`~exoframe.recording.reader.Recording`), not the exporter's.
"""

from __future__ import annotations

import json
import os
import pty
import termios
import time
from pathlib import Path

import numpy as np
import pytest

pq = pytest.importorskip("pyarrow.parquet")

from exoframe.cli.main import main  # noqa: E402
from exoframe.datasets.lerobot import ExportError, export_lerobot, interpolate  # noqa: E402
from exoframe.recording.reader import Recording  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "profiles/demo.toml"
RATE = 500.0
EP_S, RESET_S = 0.8, 0.1
TASK = "wipe the table"


@pytest.fixture(scope="module")
def three(tmp_path_factory):
    """``exoframe run --task ... --episodes 3``: its output directory."""
    out = tmp_path_factory.mktemp("three")
    rc = main(["run", "--profile", str(DEMO), "--task", TASK, "--episodes", "3", "--episode-s", str(EP_S),
               "--reset-s", str(RESET_S), "--out", str(out), "--quiet"])
    assert rc == 0
    return out


@pytest.fixture(scope="module")
def keyed(tmp_path_factory):
    """Another operator's session of 2 episodes driven by the loop's key actions at set times: episode 0's first
    attempt re-recorded at 0.2 s, the kept episode 0 re-recorded again from its reset, episode 1 ended at 0.3 s."""
    from exoframe.cli import collect
    from exoframe.profile import load_profile
    from exoframe.runtime import RunOptions, build_session
    from exoframe.runtime.episodes import check_plan

    out = tmp_path_factory.mktemp("keyed")
    text = DEMO.read_text().replace('name = "demo"', 'name = "operator-b"', 1)
    assert "operator-b" in text
    (out / "b.toml").write_text(text)
    profile = load_profile(str(out / "b.toml"))
    plan = check_plan(2, 0.5, 0.1, TASK, RATE)
    opts = RunOptions(duration_s=plan.session_s(RATE), rate_hz=RATE, out_dir=str(out / "run"),
                      extras=collect.extras(plan, TASK))
    (out / "run").mkdir()
    session = build_session(profile, opts)
    loop = collect.attach(session, profile, plan)
    acts = loop.keys()
    fired = set()

    def before(s, i, t):
        for key, when, phase, attempt in (("left", 0.2, "episode", 1), ("r", 0.0, "reset", 2),
                                          ("n", 0.3, "episode", 4)):
            if (key, attempt) not in fired and loop.phase == phase and loop.attempt == attempt and \
                    t - loop._started >= when - 1e-9:
                fired.add((key, attempt))
                acts[key]()
        loop.before_tick(s, i, t)

    session.run(before_tick=before)
    loop.close(session.clock.now())
    rows, index = np.array(session.trace.rows()), dict(session.trace.index)
    session.trace.close()
    return out / "run", loop, rows, index


def _parquet(root, rel):
    return pq.read_table(Path(root) / rel).to_pydict()


def test_three_episodes_in_one_session_have_their_task_and_lengths(three, tmp_path):
    summ = json.loads((three / "summary.json").read_text())
    kept = summ["episodes"]["kept"]
    assert [k["episode_index"] for k in kept] == [0, 1, 2]
    assert [round(k["end_s"] - k["start_s"], 9) for k in kept] == [EP_S] * 3
    assert [round(b["start_s"] - a["end_s"], 9) for a, b in zip(kept, kept[1:])] == [RESET_S] * 2
    r = export_lerobot([three / "run.mcap"], tmp_path / "ds")
    assert r.episodes == 3 and r.tasks == [TASK] and not r.dropped
    ep = _parquet(tmp_path / "ds", "meta/episodes/chunk-000/file-000.parquet")
    n = int(round(EP_S * 50))
    assert ep["length"] == [n] * 3
    assert ep["dataset_from_index"] == [0, n, 2 * n] and ep["dataset_to_index"] == [n, 2 * n, 3 * n]
    assert ep["tasks"] == [[TASK]] * 3
    assert ep["exoframe/profile"] == ["demo"] * 3 and ep["exoframe/device"] == ["sim-exo"] * 3
    assert json.loads(ep["exoframe/plugins"][0])["slave"] == "pybullet"
    info = json.loads((tmp_path / "ds/meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["total_frames"] == 3 * n and info["fps"] == 50
    assert info["features"]["observation.state"]["names"][0] == "panda_joint1"
    assert info["features"]["observation.exo_state"]["shape"] == [9]
    d = _parquet(tmp_path / "ds", "data/chunk-000/file-000.parquet")
    assert d["frame_index"][:n] == list(range(n)) and d["index"] == list(range(3 * n))
    assert d["episode_index"] == [0] * n + [1] * n + [2] * n


def test_the_slave_holds_during_resets(three):
    rec = Recording(three / "run.mcap")
    cols, rows = rec.trace_rows()
    ix = {c: i for i, c in enumerate(cols)}
    kept = json.loads((three / "summary.json").read_text())["episodes"]["kept"]
    qc = rows[:, ix["q_c_panda_joint1"]: ix["q_c_panda_joint1"] + 7]
    t = rows[:, 0]
    for a, b in zip(kept, kept[1:]):
        reset = (t >= a["end_s"] + 2.5 / RATE) & (t < b["start_s"] - 1e-9)  # the first held tick on
        assert reset.sum() >= RESET_S * RATE - 4
        assert np.ptp(qc[reset], axis=0).max() == 0.0  # the command is frozen: the slave holds
        assert rows[reset, ix["engaged"]].max() == 0.0
        during = (t >= a["start_s"]) & (t < a["end_s"])
        assert np.ptp(qc[during], axis=0).max() > 1e-4  # and moved while teleoperated


def test_rerecorded_episode_replaces_its_predecessor(keyed, tmp_path):
    run, loop, _, _ = keyed
    assert loop.discarded == 2
    kept = loop.kept
    assert [(k["episode_index"], k["attempt"]) for k in kept] == [(0, 3), (1, 4)]
    r = export_lerobot([run / "run.mcap"], tmp_path / "ds")
    ep = _parquet(tmp_path / "ds", "meta/episodes/chunk-000/file-000.parquet")
    assert ep["exoframe/recording_episode"] == [0, 1]
    assert ep["exoframe/start_s"] == pytest.approx([kept[0]["start_s"], kept[1]["start_s"]], abs=1e-9)
    assert ep["length"] == [25, 15]  # the full 0.5 s; the 0.3 s ended early
    assert r.episodes == 2 and not r.dropped


def test_frames_equal_the_mcap_at_their_timestamps(three, tmp_path):
    """100 sampled frames: at 50 fps on the 500 Hz sim clock every frame time is a tick's, so each frame is that
    tick's values (float32); at 30 fps each frame lies within half its neighbours' step of the nearer tick."""
    rec = Recording(three / "run.mcap")
    cols, rows = rec.trace_rows()
    ix = {c: i for i, c in enumerate(cols)}
    kept = json.loads((three / "summary.json").read_text())["episodes"]["kept"]
    exo = rec.session["exo_joints"]
    slave = rec.session["slave_joints"]

    def expected(block):
        i = ix[block]
        return rows[:, i: i + 7]

    ref = {"observation.state": expected(f"q_r_{slave[0]}"), "action": expected(f"q_c_{slave[0]}"),
           "observation.exo_state": np.hstack([expected(f"q_h_{exo[0]}"), rows[:, ix["arm_upper_m"]:
                                                                                ix["arm_upper_m"] + 2]]),
           "observation.wrench": rows[:, ix["f_x"]: ix["f_x"] + 6]}
    arm = ref["observation.exo_state"][:, 7:]
    for j, key in enumerate(("upper_arm", "forearm")):  # not sensed (NaN): the profile's length
        arm[np.isnan(arm[:, j]), j] = rec.session["arm_lengths_mm"][key] * 1e-3
    rng = np.random.default_rng(34)
    for fps in (50, 30):
        root = tmp_path / f"ds{fps}"
        export_lerobot([three / "run.mcap"], root, fps=fps)
        d = _parquet(root, "data/chunk-000/file-000.parquet")
        picks = rng.choice(len(d["index"]), size=100, replace=len(d["index"]) < 100)
        for k in picks:
            t_abs = kept[d["episode_index"][k]]["start_s"] + d["timestamp"][k]
            j = int(np.searchsorted(rows[:, 0], t_abs - 1e-7))
            for key, val in ref.items():
                got = np.asarray(d[key][k], dtype=np.float64)
                if fps == 50:
                    assert abs(rows[j, 0] - t_abs) < 1e-6
                    np.testing.assert_allclose(got, val[j], rtol=1e-6, atol=1e-7, err_msg=key)
                else:
                    lo, hi = (j - 1, j) if rows[j, 0] > t_abs + 1e-6 else (j, min(j + 1, len(rows) - 1))
                    step = np.abs(val[hi] - val[lo])
                    near = val[lo] if t_abs - rows[lo, 0] <= rows[hi, 0] - t_abs else val[hi]
                    assert np.all(np.abs(got - near) <= step / 2 + 1e-6 + 1e-6 * np.abs(near)), key


def test_pose_action_is_the_scaled_target(three, tmp_path):
    rec = Recording(three / "run.mcap")
    cols, rows = rec.trace_rows()
    i = cols.index("target_x")
    kept = json.loads((three / "summary.json").read_text())["episodes"]["kept"]
    export_lerobot([three / "run.mcap"], tmp_path / "ds", action="pose")
    info = json.loads((tmp_path / "ds/meta/info.json").read_text())
    assert info["features"]["action"]["names"] == ["x", "y", "z", "qx", "qy", "qz", "qw"]
    d = _parquet(tmp_path / "ds", "data/chunk-000/file-000.parquet")
    for k in range(0, len(d["index"]), 7):
        j = int(np.searchsorted(rows[:, 0], kept[d["episode_index"][k]]["start_s"] + d["timestamp"][k] - 1e-7))
        np.testing.assert_allclose(d["action"][k], rows[j, i: i + 7], rtol=1e-6, atol=1e-7)


def test_interpolation_matches_a_closed_form():
    t = np.arange(0, 1.0001, 0.002)
    v = np.stack([3 * t - 1, np.sin(2 * np.pi * t)], axis=1)
    g = np.arange(0, 1.0, 1 / 30)
    got = interpolate(t, v, g)
    np.testing.assert_allclose(got[:, 0], 3 * g - 1, atol=1e-12)  # linear: exact
    # the stated bound h^2 max|f''| / 8 for the sine, h = 2 ms
    assert np.abs(got[:, 1] - np.sin(2 * np.pi * g)).max() <= 0.002 ** 2 * (2 * np.pi) ** 2 / 8 + 1e-15


def test_two_operators_merge_with_one_task_table(three, keyed, tmp_path):
    run, *_ = keyed
    r = export_lerobot([three / "run.mcap", run / "run.mcap"], tmp_path / "ds")
    assert r.episodes == 5 and r.tasks == [TASK]
    import pandas as pd

    tasks = pd.read_parquet(tmp_path / "ds/meta/tasks.parquet")
    assert list(tasks.index) == [TASK] and list(tasks["task_index"]) == [0]
    ep = _parquet(tmp_path / "ds", "meta/episodes/chunk-000/file-000.parquet")
    assert ep["exoframe/profile"] == ["demo"] * 3 + ["operator-b"] * 2
    assert ep["episode_index"] == list(range(5))
    d = _parquet(tmp_path / "ds", "data/chunk-000/file-000.parquet")
    assert set(d["task_index"]) == {0} and d["index"] == list(range(r.frames))
    stats = json.loads((tmp_path / "ds/meta/stats.json").read_text())
    state = np.array(d["observation.state"], dtype=np.float64)
    assert stats["observation.state"]["count"] == [r.frames]  # over all frames of both recordings
    np.testing.assert_allclose(stats["observation.state"]["mean"], state.mean(0), rtol=1e-6)
    np.testing.assert_allclose(stats["observation.state"]["q50"], np.quantile(state, 0.5, axis=0), rtol=1e-6)


def test_another_joint_count_is_refused_by_name(three, tmp_path):
    out = tmp_path / "three_joints"
    assert main(["run", "--profile", str(DEMO), "--slave", "example-slave", "--duration", "0.1", "--out",
                 str(out), "--quiet"]) == 0
    with pytest.raises(ExportError) as e:
        export_lerobot([three / "run.mcap", out / "run.mcap"], tmp_path / "ds")
    msg = str(e.value)
    assert str(out / "run.mcap") in msg and "3 joints (yaw, shoulder, elbow)" in msg and "7" in msg
    assert not (tmp_path / "ds").exists()  # nothing half-written


def test_truncated_recording_exports_whole_episodes_and_says_what_it_dropped(three, tmp_path):
    # cut in the middle of the chunk that holds the middle of episode 1 (a byte fraction would not do: where the
    # robots' meshes land in the file depends on when their side process delivers them)
    from mcap.reader import make_reader

    with open(three / "run.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    t_mid_ns = summary.statistics.message_start_time + int((EP_S + RESET_S + EP_S / 2) * 1e9)
    chunk = next(c for c in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
                 if c.message_end_time >= t_mid_ns)
    data = (three / "run.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: chunk.chunk_start_offset + chunk.chunk_length // 2])
    r = export_lerobot([cut], tmp_path / "ds")
    assert 1 <= r.episodes < 3
    ep = _parquet(tmp_path / "ds", "meta/episodes/chunk-000/file-000.parquet")
    assert ep["length"] == [int(round(EP_S * 50))] * r.episodes  # whole episodes only
    assert r.dropped and all("cut off" in d for d in r.dropped)
    assert f"episode {r.episodes} " in r.dropped[0]


def test_bad_export_options_are_refused(three, tmp_path):
    for kw, what in (({"fps": 0}, "--fps"), ({"fps": 2000}, "--fps"), ({"action": "torque"}, "--action")):
        with pytest.raises(ExportError, match=what):
            export_lerobot([three / "run.mcap"], tmp_path / "x", **kw)
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "keep.txt").write_text("mine")
    with pytest.raises(ExportError, match="not an empty directory"):
        export_lerobot([three / "run.mcap"], tmp_path / "full")
    assert (tmp_path / "full" / "keep.txt").read_text() == "mine"
    with pytest.raises(ExportError, match="not an empty directory"):  # --force replaces only a dataset
        export_lerobot([three / "run.mcap"], tmp_path / "full", force=True)
    export_lerobot([three / "run.mcap"], tmp_path / "ds")
    r = export_lerobot([three / "run.mcap"], tmp_path / "ds", fps=25, force=True)
    assert json.loads((tmp_path / "ds/meta/info.json").read_text())["total_frames"] == r.frames


def test_bad_episode_flags_are_refused_before_anything_starts(tmp_path, capsys):
    base = ["run", "--profile", str(DEMO), "--out", str(tmp_path / "x"), "--quiet"]
    for extra, what in ((["--episodes", "0"], "--episodes"), (["--episodes", "2", "--episode-s", "nan"],
                                                                 "--episode-s"),
                        (["--episodes", "2", "--reset-s", "-1"], "--reset-s"), (["--task", " "], "--task"),
                        (["--episodes", "2", "--role", "master", "--link", "zenoh"], "in-process")):
        assert main(base + extra) != 0
        assert what in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_episode_keys_through_a_terminal():
    from exoframe.cli.estop_key import EstopKeyListener, key_names

    assert key_names("\x1b[Cn\x1b[Dr\x1bq ") == ["right", "n", "left", "r", "esc", "q", " "]

    class _Stream:
        def __init__(self, fd):
            self.fd = fd

        def fileno(self):
            return self.fd

    master, slave = pty.openpty()
    before = termios.tcgetattr(slave)
    hits, estops = [], []
    with EstopKeyListener(lambda: estops.append(1), _Stream(slave),
                          actions={"right": lambda: hits.append("right"), " ": lambda: hits.append("bad")}):
        os.write(master, b"\x1b[C")
        deadline = time.monotonic() + 2.0
        while not hits and time.monotonic() < deadline:
            time.sleep(0.01)
        os.write(master, b" ")
        deadline = time.monotonic() + 2.0
        while not estops and time.monotonic() < deadline:
            time.sleep(0.01)
    assert hits == ["right"] and estops == [1]  # the e-stop key cannot be rebound
    assert termios.tcgetattr(slave) == before
    os.close(master)
    os.close(slave)
