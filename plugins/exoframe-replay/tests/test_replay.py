"""The replay master: a recorded operator replayed through the normal master station (issue 19)."""

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_protobuf.decoder import DecoderFactory

from exoframe.exceptions import ConfigError
from exoframe.exo.model import ExoModel
from exoframe.kinds.master import MasterContext
from exoframe.profile import load_profile
from exoframe.runtime import RunOptions, build_session
from exoframe.testing import check_master
from exoframe_replay.master import ReplayMaster

ROOT = Path(__file__).resolve().parents[3]
DEMO = str(ROOT / "profiles/demo.toml")
TICKS = 250


def _slave_q(path):
    with open(path, "rb") as f:
        r = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        return np.array([[j.position for j in d.joints]
                         for _, _, _, d in r.iter_decoded_messages(topics=["/slave/joint_states"])])


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """A 0.5 s sim-clock demo run (sim-exo -> pybullet Panda) and its run.mcap."""
    out = tmp_path_factory.mktemp("orig")
    s = build_session(load_profile(DEMO), RunOptions(duration_s=TICKS / 500.0, out_dir=str(out)))
    s.run()
    s.trace.close()  # finishes run.mcap
    return out / "run.mcap"


def _replay(recording, out, duration_s=2.0, **kw):
    opts = RunOptions(master="replay", master_config={"file": str(recording)}, duration_s=duration_s,
                      out_dir=str(out), **kw)
    s = build_session(load_profile(DEMO), opts)
    s.run()
    s.trace.close()
    assert s.trace.writer.error is None, s.trace.writer.error  # run.mcap is whole (its footer written)
    return s, s.summary()


def test_same_slave_replay_reproduces_the_slave_trajectory_and_ends_at_the_end_of_file(recording, tmp_path):
    s, summary = _replay(recording, tmp_path)  # asked for 2 s: the file's end (0.5 s) ends the session
    assert s.ticks_done == TICKS and summary["stopped_early"] is None and summary["faults"] == []
    q0, q1 = _slave_q(recording), _slave_q(tmp_path / "run.mcap")
    assert q0.shape == q1.shape == (TICKS, 7)
    assert np.abs(q1 - q0).max() <= 1e-9
    assert np.ptp(q0, axis=0).max() > 1e-3  # the operator moved the arm: not a trivial match of rest poses


def test_replay_into_the_iiwa_runs_without_faults(recording, tmp_path):
    s, summary = _replay(recording, tmp_path, slave_config={"robot": "kuka_iiwa"})
    assert s.ticks_done == TICKS and summary["faults"] == []
    q = _slave_q(tmp_path / "run.mcap")
    assert q.shape == (TICKS, 7) and np.ptp(q, axis=0).max() > 1e-3  # it drives the iiwa


def test_replay_master_conformance(recording):
    check_master(lambda ctx: ReplayMaster(ReplayMaster.Config(file=str(recording)), ctx))


def test_bad_recordings_name_the_file(recording, tmp_path):
    data = recording.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    future = tmp_path / "future.mcap"
    with open(future, "wb") as f:
        w = Writer(f)
        w.start(profile="exoframe", library="test")
        w.add_metadata("exoframe.session", {"format_version": "7", "session": "{}"})
        w.finish()
    bad = tmp_path / "bad.mcap"
    flipped = bytearray(data)
    with open(recording, "rb") as f:  # a chunk holding joint states (the recording also has scene-only chunks)
        summ = make_reader(f).get_summary()
    js = next(c.id for c in summ.channels.values() if c.topic == "/exo/joint_states")
    chunk = [ci for ci in summ.chunk_indexes if js in ci.message_index_offsets][1]
    mid = chunk.chunk_start_offset + chunk.chunk_length // 2
    for k in range(mid, mid + 64):  # inside a chunk of joint states: its CRC fails
        flipped[k] ^= 0x5A
    bad.write_bytes(bytes(flipped))
    prof = load_profile(DEMO)
    ctx = MasterContext(profile=prof, dt_s=0.002, exo=ExoModel(prof.arm.upper_arm_mm, prof.arm.forearm_mm))
    for path, what in ((cut, "truncated"), (bad, "corrupt"), (future, "format version 7 is newer"),
                       (tmp_path / "none.mcap", "no such")):
        with pytest.raises(ConfigError) as err:
            ReplayMaster(ReplayMaster.Config(file=str(path)), ctx)
        text = str(err.value)
        assert str(path) in text and what in text and "\n" not in text
