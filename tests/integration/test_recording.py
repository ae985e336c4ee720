"""Issue 19: the MCAP log of a run, read back with the ``mcap`` reader (never with the writer's code)."""

import io
import json
import os
import signal
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from killed_runs import kill, start_run, ticked_s
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory

from exoframe.cli.main import main
from exoframe.profile import load_profile
from exoframe.recording.reader import Recording
from exoframe.runtime import RunOptions, build_session

ROOT = Path(__file__).resolve().parents[2]
DEMO = str(ROOT / "profiles/demo.toml")
RATE_HZ = 500.0
DURATION_S = 0.5
TICKS = int(DURATION_S * RATE_HZ)
PER_TICK = {  # topic: (schema name, schema encoding, message encoding)
    "/exo/joint_states": ("foxglove.JointStates", "protobuf", "protobuf"),
    "/slave/joint_states": ("foxglove.JointStates", "protobuf", "protobuf"),
    "/slave/joint_command": ("foxglove.JointStates", "protobuf", "protobuf"),
    "/tf": ("foxglove.FrameTransforms", "protobuf", "protobuf"),
    "/slave/wrench": ("exoframe.Wrench", "jsonschema", "json"),
    "/master/feedback": ("exoframe.MasterFeedback", "jsonschema", "json"),
    "/slave/status": ("exoframe.SlaveStatus", "jsonschema", "json"),
    "/timing": ("exoframe.TickTiming", "jsonschema", "json"),
    "/passivity": ("exoframe.Passivity", "jsonschema", "json"),
}
OTHER = {"/faults": ("foxglove.Log", "protobuf", "protobuf"), "/events": ("foxglove.Log", "protobuf", "protobuf"),
         "/session": ("exoframe.Session", "jsonschema", "json"),
         # issue 31: both robots and the wrench arrow for Foxglove's 3D panel (test_recording_scene.py)
         "/scene/robots": ("foxglove.SceneUpdate", "protobuf", "protobuf"),
         "/scene/wrench": ("foxglove.SceneUpdate", "protobuf", "protobuf")}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A 0.5 s sim-clock demo run with its trace rows (the exact float64 values the loop recorded)."""
    out = tmp_path_factory.mktemp("rec")
    s = build_session(load_profile(DEMO), RunOptions(duration_s=DURATION_S, rate_hz=RATE_HZ, out_dir=str(out)))
    s.run()
    rows = np.array(s.trace.rows())
    s.trace.close()  # finishes trace.csv and run.mcap (the plots of write_outputs are not needed here)
    return out, s, rows, s.summary()


def _decoded(path, topics=None):
    with open(path, "rb") as f:
        r = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        out = []
        for sch, ch, m, dec in r.iter_decoded_messages(topics=[t for t in topics if t in OTHER or
                                                                 PER_TICK[t][2] == "protobuf"]
                                                       if topics else None):
            out.append((ch.topic, m.log_time, m.publish_time, dec))
        for sch, ch, m in r.iter_messages(topics=topics):
            if ch.message_encoding == "json":
                out.append((ch.topic, m.log_time, m.publish_time, json.loads(m.data)))
    return out


def test_channels_schemas_counts_and_timestamps(recorded):
    out, s, rows, summary = recorded
    with open(out / "run.mcap", "rb") as f:
        r = make_reader(f, validate_crcs=True)
        summ = r.get_summary()
        found = {c.topic: (summ.schemas[c.schema_id].name, summ.schemas[c.schema_id].encoding, c.message_encoding)
                 for c in summ.channels.values()}
        assert found == {**PER_TICK, **OTHER}
        counts = {summ.channels[k].topic: v for k, v in summ.statistics.channel_message_counts.items()}
        assert summ.statistics.chunk_count >= 2  # flushed during the run, not once at the end
        # a chunk is closed (and the file flushed) before the unflushed messages span 100 ms of session time
        ends = sorted(ci.message_end_time for ci in summ.chunk_indexes)
        assert max(np.diff([0] + ends)) <= 100_000_000, np.diff([0] + ends)
        times = {t: [] for t in found}
        for _, ch, m in r.iter_messages(log_time_order=False):
            times[ch.topic].append((m.log_time, m.publish_time))
        meta = {m.name: m.metadata for m in r.iter_metadata()}
        att = {a.name: a.data for a in r.iter_attachments()}
    assert s.ticks_done == TICKS and s.recorder.dropped_blocks == 0 and s.recorder.error is None
    dt_ns = round(1e9 / RATE_HZ)
    for topic in PER_TICK:
        assert counts[topic] == TICKS, topic
        lt = np.array([a for a, _ in times[topic]])
        assert [b for _, b in times[topic]] == list(lt), f"{topic}: publish time != log time"
        # the sim clock's own times, i * dt
        np.testing.assert_array_equal(lt, np.round(np.arange(TICKS) * (1.0 / RATE_HZ) * 1e9).astype(np.int64))
        assert (np.diff(lt) > 0).all() and abs(np.diff(lt) - dt_ns).max() <= 1
    assert counts["/session"] == 1
    assert meta["exoframe.session"]["format_version"] == "1"
    sess = json.loads(meta["exoframe.session"]["session"])
    assert sess["plugins"]["slave"]["name"] == "pybullet" and sess["plugins"]["master"]["version"]
    assert tomllib.loads(att["profile.toml"].decode())["name"] == "demo"
    assert b'name="forearm_length"' in att["exo.urdf"] or b"forearm" in att["exo.urdf"]
    assert b"<robot" in att["slave.urdf"]


def test_messages_carry_the_traced_values(recorded):
    out, s, rows, _ = recorded
    ix = s.trace.index
    msgs = _decoded(out / "run.mcap", ["/slave/joint_states", "/exo/joint_states", "/slave/wrench", "/tf"])
    by = {}
    for topic, _, _, d in msgs:
        by.setdefault(topic, []).append(d)
    sj = s.slave.slave.joint_names
    q_r = np.array([[j.position for j in d.joints] for d in by["/slave/joint_states"]])
    np.testing.assert_array_equal(q_r, rows[:, ix[f"q_r_{sj[0]}"]: ix[f"q_r_{sj[0]}"] + len(sj)])
    ej = s.master.exo.joint_names
    tau = np.array([[j.effort for j in d.joints[:7]] for d in by["/exo/joint_states"]])
    np.testing.assert_array_equal(tau, rows[:, ix[f"tau_h_{ej[0]}"]: ix[f"tau_h_{ej[0]}"] + 7])
    arm = np.array([[d.joints[-2].position, d.joints[-1].position] for d in by["/exo/joint_states"]])
    np.testing.assert_array_equal(arm, rows[:, ix["arm_upper_m"]: ix["arm_upper_m"] + 2])
    prof = load_profile(DEMO).arm  # the sim exo senses the profile's lengths
    np.testing.assert_allclose(arm, [[prof.upper_arm_mm * 1e-3, prof.forearm_mm * 1e-3]] * TICKS, rtol=0, atol=1e-9)
    ee = np.array([[t.translation.x, t.translation.y, t.translation.z] for d in by["/tf"] for t in d.transforms
                   if t.child_frame_id == "slave_ee"])
    np.testing.assert_array_equal(ee, rows[:, ix["ee_r_x"]: ix["ee_r_x"] + 3])
    fz = np.array([np.nan if d["force"]["z"] is None else d["force"]["z"] for d in by["/slave/wrench"]])
    np.testing.assert_array_equal(fz, rows[:, ix["f_z"]])


def test_export_gives_the_trace_csv_and_info_lists_the_channels(recorded, tmp_path, capsys):
    out, *_ = recorded
    assert main(["record", "export", str(out / "run.mcap"), "--csv", str(tmp_path / "x.csv")]) == 0
    a, b = pd.read_csv(out / "trace.csv"), pd.read_csv(tmp_path / "x.csv")
    assert list(a.columns) == list(b.columns) and a.shape == b.shape == (TICKS, a.shape[1])
    qd = [c for c in a.columns if c.startswith("q_d_")]  # rebuilt as q_h + (q_d - q_h): to rounding
    pd.testing.assert_frame_equal(a.drop(columns=qd), b.drop(columns=qd), check_exact=True)
    np.testing.assert_allclose(b[qd].to_numpy(), a[qd].to_numpy(), rtol=0, atol=1e-12)
    capsys.readouterr()
    assert main(["record", "info", str(out / "run.mcap")]) == 0
    text = capsys.readouterr().out
    assert f"{TICKS} ticks at 500 Hz" in text and "faults: 0" in text
    for topic in PER_TICK:
        assert any(line.split()[0] == topic and f"{TICKS} messages" in line for line in text.splitlines()), topic


def test_no_record_writes_no_mcap(tmp_path):
    # the template's ideal arm: no physics to build for a check of the output files
    s = build_session(load_profile(DEMO), RunOptions(duration_s=0.02, out_dir=str(tmp_path), mcap=False,
                                                     slave="example-slave", mapping="joint-copy"))
    s.run()
    s.trace.close()
    assert s.recorder is None and (tmp_path / "trace.csv").exists() and not (tmp_path / "run.mcap").exists()


def test_sigkilled_run_leaves_a_readable_recording(tmp_path):
    out = tmp_path / "run"
    proc = start_run(out, tmp_path)
    try:
        t_run = ticked_s(out / "trace.csv", until_s=2.0, timeout_s=60.0)  # 2 s of ticks (the tick thread's CSV)
    finally:
        kill(proc)
    data = (out / "run.mcap").read_bytes()
    times = []
    # the mcap reader reads the records in order (CRCs checked) up to the kill, where the file ends mid-way
    reader = StreamReader(io.BytesIO(data), skip_magic=False, validate_crcs=True)
    try:
        for rec in reader.records:
            if isinstance(rec, Message):
                times.append(rec.log_time)
    except Exception:
        pass  # the cut-off record at the end
    assert times, "nothing readable"
    span_s = (max(times) - min(times)) * 1e-9
    assert span_s >= 1.5, f"only {span_s:.3f} s of ticks readable after a kill {t_run:.3f} s into the run"
    rec = Recording(out / "run.mcap")  # exoframe's own reader: up to the last whole record, saying what was cut
    assert rec.truncated is not None and rec.info()["ticks"] >= 0.75 * 500 * span_s


def _future_file(path):
    from mcap.writer import Writer

    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="exoframe", library="test")
        w.add_metadata("exoframe.session", {"format_version": "2", "session": "{}"})
        w.finish()


def test_corrupt_and_future_recordings_are_refused_in_one_line(recorded, tmp_path, capsys):
    out, *_ = recorded
    data = (out / "run.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:40])  # inside the header: not one whole message
    bad = tmp_path / "bad.mcap"
    flipped = bytearray(data)
    for k in range(len(data) // 3, len(data) // 3 + 64):  # inside the first chunks' data: a CRC that fails
        flipped[k] ^= 0x5A
    bad.write_bytes(bytes(flipped))
    future = tmp_path / "future.mcap"
    _future_file(future)
    for path, what in ((cut, "truncated MCAP recording with no whole message"), (bad, "corrupt"),
                       (future, "format version 2 is newer")):
        capsys.readouterr()
        assert main(["record", "info", str(path)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and str(path) in err and what in err, err
        capsys.readouterr()
        assert main(["replay", str(path), "--out", str(tmp_path / "r")]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and str(path) in err and what in err, err


def test_a_stalled_writer_process_drops_blocks_and_never_stalls_the_loop(tmp_path):
    """The writer process stopped (SIGSTOP) for a whole run: the ring fills, the loop's further blocks are
    dropped from the ring and counted, every tick still runs, and the resumed writer reads the dropped blocks
    from the spill file: the MCAP and trace.csv hold every tick, in order."""
    from exoframe.recording.writer import RING_BLOCKS
    from exoframe.runtime.trace import BLOCK_ROWS

    block_rows = max(1, min(BLOCK_ROWS, int(RATE_HZ * 0.05)))  # the session's block: 50 ms of rows
    ticks = (RING_BLOCKS + 22) * block_rows  # 22 blocks more than the ring holds
    s = build_session(load_profile(DEMO), RunOptions(duration_s=ticks / RATE_HZ, rate_hz=RATE_HZ,
                                                     out_dir=str(tmp_path)))
    assert s.trace.buffer.shape[0] == block_rows
    assert s.recorder.wait_ready()  # started (its start-up overlaps the set-up), then stopped
    os.kill(s.recorder.pid, signal.SIGSTOP)
    try:
        s.run()
        assert s.ticks_done == ticks
        assert s.recorder.dropped_blocks == ticks // block_rows - RING_BLOCKS
    finally:
        os.kill(s.recorder.pid, signal.SIGCONT)
    s.trace.close()  # sends the end: the resumed writer finishes the file (summary.json reports the counts)
    assert s.recorder.error is None and s.recorder.dropped_blocks == ticks // block_rows - RING_BLOCKS
    with open(tmp_path / "run.mcap", "rb") as f:
        r = make_reader(f, validate_crcs=True)
        summ = r.get_summary()
        counts = {summ.channels[k].topic: v for k, v in summ.statistics.channel_message_counts.items()}
        events = [m.data for _, ch, m in r.iter_messages(topics=["/events"])]
        lt = np.array([m.log_time for _, ch, m in r.iter_messages(topics=["/timing"], log_time_order=False)])
    for topic in PER_TICK:
        assert counts[topic] == ticks, topic
    np.testing.assert_array_equal(lt, np.round(np.arange(ticks) * (1.0 / RATE_HZ) * 1e9).astype(np.int64))
    assert any(f"{ticks // block_rows - RING_BLOCKS} blocks read back from the spill file".encode() in e
               for e in events), events
    # trace.csv, written by the same writer process, lacks none of them either
    csv = pd.read_csv(tmp_path / "trace.csv")
    assert s.recorder.csv_rows == ticks and len(csv) == ticks
    np.testing.assert_array_equal(csv["t_s"].to_numpy(), np.arange(ticks) / RATE_HZ)
