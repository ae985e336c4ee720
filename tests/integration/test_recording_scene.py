"""Issue 31: a recording Foxglove shows fully -- both robots as glTF models on ``/scene/robots`` posed by their
link frames in ``/tf``, the wrench as an arrow on ``/scene/wrench``, the exo beside the slave as in the live
view -- read back with the ``mcap`` reader, the link frames checked against the stations' own forward
kinematics (the recorded ``exo_ee`` and ``slave_ee``)."""

import json
import re
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from exoframe.profile import load_profile
from exoframe.recording.scene_messages import arrow_geometry
from exoframe.runtime import RunOptions, build_session
from exoframe.view.scene import ARROW_MIN_N, EXO_BASE_IN_VIEW_M

ROOT = Path(__file__).resolve().parents[2]
DEMO = str(ROOT / "profiles/demo.toml")
#: the demo Panda's hand touches a wall facing it at x = 0.3522 m (tests/integration/test_contact_reflex.py)
WALL = {"obstacles": [{"kind": "wall", "axis": "x", "surface_m": 0.352}]}


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    out = tmp_path_factory.mktemp("scene")
    s = build_session(load_profile(DEMO), RunOptions(duration_s=0.3, rate_hz=500.0, out_dir=str(out), scene=WALL,
                                                     clock="sim"))
    s.run()
    s.trace.close()
    msgs = {}
    with open(out / "run.mcap", "rb") as f:
        r = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        for sch, ch, m in r.iter_messages():
            if ch.message_encoding == "json":
                msgs.setdefault(ch.topic, []).append((m.log_time, json.loads(m.data)))
        f.seek(0)
        r = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        for sch, ch, m, dec in r.iter_decoded_messages(topics=["/scene/robots", "/scene/wrench", "/tf"]):
            msgs.setdefault(ch.topic, []).append((m.log_time, dec))
    return s, msgs


def _compose(tfs, parent, child):
    """The 4x4 pose of ``child`` in ``parent`` through the tree of ``tfs`` ({child: (parent, 4x4)})."""
    chain = np.eye(4)
    frame = child
    while frame != parent:
        up, t = tfs[frame]
        chain = t @ chain
        frame = up
    return chain


def _matrix(tr):
    q = tr.rotation
    x, y, z, w = q.x, q.y, q.z, q.w
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = (tr.translation.x, tr.translation.y, tr.translation.z)
    return m


def test_both_robots_are_scene_entities_with_gltf_models(recording):
    s, msgs = recording
    robots = msgs["/scene/robots"]
    assert robots and robots[0][0] == min(t for t, _ in msgs["/tf"])  # at the recording's first tick
    ents = {e.id: e for e in robots[0][1].entities}
    exo = {k for k in ents if k.startswith("exo/")}
    slave = {k for k in ents if k.startswith("slave/")}
    assert {"exo/base_link", "exo/link_3", "exo/upper_arm_slider", "exo/handle"} <= exo
    assert {f"slave/panda_link{i}" for i in range(8)} | {"slave/panda_hand", "slave/panda_leftfinger"} <= slave
    for e in ents.values():
        assert e.frame_id == e.id and e.frame_locked and len(e.models) == 1
        m = e.models[0]
        assert m.media_type == "model/gltf-binary" and m.data[:4] == b"glTF" and len(m.data) > 500
    # the Panda's meshes are the URDF's visual meshes (MBs), not boxes
    assert sum(len(ents[k].models[0].data) for k in slave) > 1_000_000


def test_link_frames_reach_the_recorded_end_effectors(recording):
    """Composing the recorded link frames from the base to the tip gives the stations' own end-effector
    poses (pinocchio's forward kinematics in the loop), for both robots, and the exo stands beside the slave."""
    s, msgs = recording
    ee_slave = s.slave.slave.ee_frame
    checked = 0
    for t, tf in msgs["/tf"]:
        tfs = {tr.child_frame_id: (tr.parent_frame_id, _matrix(tr)) for tr in tf.transforms}
        if f"slave/{ee_slave}" not in tfs:
            continue  # not a scene tick
        np.testing.assert_allclose(tfs["exo_base"][1][:3, 3], EXO_BASE_IN_VIEW_M)
        assert tfs["exo_base"][0] == "world" and tfs["slave_base"][0] == "world"
        for base, ee, tip in (("slave_base", "slave_ee", f"slave/{ee_slave}"), ("exo_base", "exo_ee", "exo/handle")):
            got = _compose(tfs, base, tip)
            want = _compose(tfs, base, ee)
            np.testing.assert_allclose(got[:3, 3], want[:3, 3], atol=2e-6, err_msg=f"{tip} at t={t}")
            np.testing.assert_allclose(got[:3, :3], want[:3, :3], atol=1e-5, err_msg=f"{tip} at t={t}")
        checked += 1
    assert checked >= 10  # 50 Hz over 0.3 s


def test_the_wrench_is_an_arrow_along_the_recorded_force(recording):
    s, msgs = recording
    wrench = dict(msgs["/slave/wrench"])
    arrows = 0
    for t, upd in msgs["/scene/wrench"]:
        (e,) = upd.entities
        assert e.id == "wrench" and e.frame_id == "slave_base"
        f = np.array([wrench[t]["force"][a] for a in "xyz"], dtype=float)
        if np.linalg.norm(f) < ARROW_MIN_N:
            assert not e.arrows
            continue
        (a,) = e.arrows
        q = a.pose.orientation
        x, y, z, w = q.x, q.y, q.z, q.w
        x_axis = np.array([1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w)])
        np.testing.assert_allclose(x_axis, f / np.linalg.norm(f), atol=1e-9)  # the arrow points along F
        arrows += 1
    assert arrows >= 1, "the wall never pushed: no arrow drawn"


def test_arrow_geometry_turns_x_onto_any_force():
    for f in ([3.0, 0, 0], [-3.0, 0, 0], [0, 0, -5.0], [1.0, -2.0, 0.5], [0.1, 0, 0]):
        geo = arrow_geometry((0.1, 0.2, 0.3), f)
        if np.linalg.norm(f) < ARROW_MIN_N:
            assert geo is None
            continue
        _, (x, y, z, w), length = geo
        x_axis = np.array([1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w)])
        np.testing.assert_allclose(x_axis, np.array(f) / np.linalg.norm(f), atol=1e-12)
        assert length == pytest.approx(min(0.4, 0.01 * np.linalg.norm(f)))


def _layout_topics(layout: dict) -> set[str]:
    """Every topic a Foxglove/Lichtblick layout's panels name (3D topics, plot series, raw-message and log
    panels' topics); a message path's topic is its part before the first ``.``, ``[`` or ``{``."""
    import re

    def topic(path: str) -> str:
        return re.match(r"(/[^.\[{]*)", path).group(1)

    out = set()
    for cfg in layout["configById"].values():
        out |= set(cfg.get("topics", {}))
        out |= {topic(p["value"]) for p in cfg.get("paths", [])}
        for key in ("topicPath", "topicToRender"):
            if cfg.get(key):
                out.add(topic(cfg[key]))
    return out


def test_the_shipped_layout_names_only_topics_the_recording_holds(recording):
    s, msgs = recording
    layout = json.loads((ROOT / "docs/foxglove_layout.json").read_text())
    topics = _layout_topics(layout)
    assert {"/scene/robots", "/scene/wrench", "/slave/wrench", "/faults"} <= topics
    with open(Path(s.opts.out_dir) / "run.mcap", "rb") as f:
        held = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert topics <= held, f"the layout names topics the recording lacks: {sorted(topics - held)}"
    # every panel the layout arranges is configured, and every configured panel is placed
    placed = set(re.findall(r'"([A-Za-z0-9]+![A-Za-z0-9_-]+)"', json.dumps(layout["layout"])))
    assert placed == set(layout["configById"])


def test_the_models_cache_is_keyed_by_the_urdf_and_its_meshes(tmp_path, monkeypatch):
    """The robots' models are built once per URDF (the Panda's meshes take ~1 s) and built anew when the URDF
    or a mesh it names changes; "off" never caches."""
    from exoframe.recording import scene_messages as sm

    urdf_dir = tmp_path / "robot"
    urdf_dir.mkdir()
    (urdf_dir / "part.stl").write_bytes(b"solid x\nendsolid x\n")
    urdf = urdf_dir / "r.urdf"
    urdf.write_text('<robot name="r"><link name="a"><visual><geometry><mesh filename="part.stl"/></geometry>'
                    '</visual></link></robot>')
    monkeypatch.setenv(sm.CACHE_ENV, str(tmp_path / "cache"))
    k1 = sm._cache_file(str(urdf), False)
    assert k1 == sm._cache_file(str(urdf), False) and k1.parent == tmp_path / "cache"
    (urdf_dir / "part.stl").write_bytes(b"solid y\n\nendsolid y\n")  # the mesh changed
    k2 = sm._cache_file(str(urdf), False)
    urdf.write_text(urdf.read_text().replace('name="a"', 'name="b"'))  # the URDF changed
    k3 = sm._cache_file(str(urdf), False)
    assert len({k1, k2, k3}) == 3
    monkeypatch.setenv(sm.CACHE_ENV, "off")
    assert sm._cache_file(str(urdf), False) is None


def test_a_starved_model_process_never_holds_up_the_recordings_end(monkeypatch, tmp_path):
    """With no cached models the robots are built in a lowest-priority process; at the recording's end (the run
    is over) models it has not delivered are built in the writer itself, and that process is killed. Here a real
    run's writer closes with the cache off, and then a scene's model process is SIGSTOPped, as a 2-process CPU
    load starves a nice-19 process: the end still draws both robots, at once."""
    import os
    import signal
    import time

    import foxglove

    from exoframe.recording import scene_messages as sm
    from exoframe.recording.session_record import _urdf_file

    monkeypatch.setenv(sm.CACHE_ENV, "off")  # the model-process path, whatever the user's cache holds
    s = build_session(load_profile(DEMO), RunOptions(duration_s=0.01, rate_hz=500.0, out_dir=str(tmp_path),
                                                     clock="sim"))
    s.run()
    t0 = time.monotonic()
    s.trace.close()
    closed_s = time.monotonic() - t0
    assert s.trace.writer.error is None, s.trace.writer.error  # the MCAP's footer was written
    assert closed_s < 60.0, closed_s  # idle ~2 s; a hung model process held it to the writer's 120 s bound
    exo = s.master.exo
    slave_joints = list(s.slave.slave.joint_names)
    scene = sm.RecordedScene(foxglove.Context(), s.trace.index, tuple(exo.joint_names),
                             tuple(exo.passive_joint_names), slave_joints, _urdf_file(s.slave))
    worker = scene._builder
    assert worker is not None, "the cache is off: the models must come from the model process"
    os.kill(worker.pid, signal.SIGSTOP)
    try:
        t0 = time.monotonic()
        scene._collect(wait=True)
        took = time.monotonic() - t0
    finally:
        if worker.is_alive():
            os.kill(worker.pid, signal.SIGCONT)
    assert scene.error is None, scene.error
    frames = sorted(scene._models)
    assert any(f.startswith("exo") for f in frames) and any(f.startswith("slave") for f in frames), frames
    assert took < 60.0, took  # idle ~1.5 s (the Panda's meshes); waiting for the stopped process is forever
    assert not worker.is_alive()  # killed and reaped (SIGKILL reaches a stopped process too)
