"""LeRobot itself loads exoframe's export: ``make test-dataset`` runs this in ``.venv-lerobot`` (lerobot, torch).

The session and the export run with the main ``.venv``'s ``exoframe`` (``EXOFRAME`` overrides the command);
the dataset is then read by ``lerobot.datasets.lerobot_dataset.LeRobotDataset(repo_id, root=DIR)`` and its
frames compared with the MCAP read by the ``mcap`` library alone (no exoframe code in this process).
Skipped where lerobot is not installed (the main ``.venv``).
"""

from __future__ import annotations

import json
import os
import runpy
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TASK = "wipe the table"
EPISODES, EP_S, RESET_S, FPS = 3, 1.0, 0.2, 50

pytest.importorskip("torch")
runpy.run_path(str(Path(__file__).with_name("torchvision_cpu.py")))
pytest.importorskip("lerobot")


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """A 3-episode sim session of the demo profile exported at 50 fps: (dataset dir, recording)."""
    tmp = tmp_path_factory.mktemp("lerobot")
    exe = os.environ.get("EXOFRAME", str(ROOT / ".venv/bin/exoframe"))
    subprocess.run([exe, "run", "--profile", str(ROOT / "profiles/demo.toml"), "--task", TASK, "--episodes",
                    str(EPISODES), "--episode-s", str(EP_S), "--reset-s", str(RESET_S), "--out", str(tmp / "run"),
                    "--quiet"], check=True, cwd=tmp)
    subprocess.run([exe, "record", "export", str(tmp / "run/run.mcap"), "--lerobot", str(tmp / "ds"), "--fps",
                    str(FPS)], check=True, cwd=tmp)
    os.environ["HF_HOME"] = str(tmp / "hf")  # LeRobot's and datasets' caches stay in the test's directory
    os.environ["HF_HUB_OFFLINE"] = "1"
    return tmp / "ds", tmp / "run/run.mcap"


def _mcap(path):
    """Per topic: (log times ns, decoded messages), read with the mcap library and its protobuf decoder."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    out = {}
    with open(path, "rb") as f:
        r = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        for _, ch, m, dec in r.iter_decoded_messages(topics=["/slave/joint_states", "/slave/joint_command",
                                                             "/exo/joint_states", "/episode"]):
            out.setdefault(ch.topic, ([], []))
            out[ch.topic][0].append(m.log_time)
            out[ch.topic][1].append(dec)
    with open(path, "rb") as f:
        for _, ch, m in make_reader(f).iter_messages(topics=["/slave/wrench"]):
            out.setdefault(ch.topic, ([], []))
            out[ch.topic][0].append(m.log_time)
            out[ch.topic][1].append(json.loads(m.data))
    with open(path, "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    session = json.loads(meta["exoframe.session"]["session"])
    return out, session


def test_lerobot_loads_the_export_and_its_frames_are_the_recording(exported):
    import numpy as np
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root, mcap = exported
    ds = LeRobotDataset("exoframe/demo", root=root)
    n_ep = int(EP_S * FPS)
    assert ds.num_episodes == EPISODES and len(ds) == EPISODES * n_ep == ds.meta.total_frames
    assert ds.fps == FPS
    eps = ds.meta.episodes
    assert list(eps["dataset_from_index"]) == [k * n_ep for k in range(EPISODES)]
    assert list(eps["dataset_to_index"]) == [(k + 1) * n_ep for k in range(EPISODES)]
    assert list(ds.meta.tasks.index) == [TASK]
    by, session = _mcap(mcap)
    slave, exo = session["slave_joints"], session["exo_joints"]
    feats = ds.meta.features
    assert feats["observation.state"]["names"] == slave and feats["action"]["names"] == slave
    assert feats["observation.exo_state"]["names"][:7] == exo
    shapes = {"observation.state": (7,), "observation.exo_state": (9,), "observation.wrench": (6,), "action": (7,)}
    starts = [t for t, m in zip(*by["/episode"]) if json.loads(m.message)["event"] == "start"]
    assert len(starts) == EPISODES
    tick = {k: {t: i for i, t in enumerate(v[0])} for k, v in by.items()}
    rng = np.random.default_rng(34)
    for idx in rng.choice(len(ds), size=100, replace=False):
        item = ds[int(idx)]
        ep, fi = int(item["episode_index"]), int(item["frame_index"])
        assert int(item["index"]) == idx and fi == idx - ep * n_ep and item["task"] == TASK
        for key, shape in shapes.items():
            assert tuple(item[key].shape) == shape
        dt_ns = 1e9 / session["rate_hz"]  # the timestamp (float32, s) to the nearest tick of the sim clock
        t_ns = starts[ep] + int(round(float(item["timestamp"]) * 1e9 / dt_ns) * dt_ns)
        assert abs(float(item["timestamp"]) - fi / FPS) < 1e-6
        i = tick["/slave/joint_states"][t_ns]  # 50 fps on the 500 Hz sim clock: every frame is at a tick
        q_r = [j.position for j in by["/slave/joint_states"][1][i].joints]
        q_c = [j.position for j in by["/slave/joint_command"][1][tick["/slave/joint_command"][t_ns]].joints]
        js = {j.name: j.position for j in by["/exo/joint_states"][1][tick["/exo/joint_states"][t_ns]].joints}
        w = by["/slave/wrench"][1][tick["/slave/wrench"][t_ns]]
        wrench = [w[g][a] if w[g][a] is not None else 0.0 for g in ("force", "torque") for a in "xyz"]
        tol = {"rtol": 1e-6, "atol": 1e-6}  # float32 storage
        np.testing.assert_allclose(item["observation.state"].numpy(), q_r, **tol)
        np.testing.assert_allclose(item["action"].numpy(), q_c, **tol)
        np.testing.assert_allclose(item["observation.exo_state"].numpy()[:7], [js[n] for n in exo], **tol)
        np.testing.assert_allclose(item["observation.wrench"].numpy(), wrench, **tol)
