"""The live view's scene without a browser: the exo drawn from the model's own URDF (its handle where the
exo model's FK puts it, for the live arm lengths), the slave's links from its URDF, the frame reader."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from exoframe.exo.model import HOME_Q_RAD, ExoModel
from exoframe.exo.urdf_builder import build_urdf
from exoframe.view.exo_visual import exo_view_urdf
from exoframe.view.frame import ViewFrame
from exoframe.view.scene import force_colour

viser = pytest.importorskip("viser")


def test_view_urdf_keeps_the_models_chain():
    a, b = pin.buildModelFromXML(build_urdf()), pin.buildModelFromXML(exo_view_urdf())
    assert list(a.names) == list(b.names)
    for pa, pb in zip(a.jointPlacements, b.jointPlacements):
        assert np.allclose(pa.homogeneous, pb.homogeneous, atol=0.0)
    assert exo_view_urdf().count("<visual>") >= 10


@pytest.mark.parametrize("upper_mm, fore_mm", [(300.0, 240.0), (370.0, 290.0)])
def test_drawn_handle_is_where_the_exo_model_puts_it(upper_mm, fore_mm):
    from exoframe.view.scene import _load_urdf

    urdf = _load_urdf(text=exo_view_urdf())
    names = list(urdf.actuated_joint_names)
    model = ExoModel(upper_mm, fore_mm)
    q = np.array(HOME_Q_RAD) + np.array([0.2, -0.1, 0.3, -0.4, 0.2, 0.1, -0.1])
    model.update(q)
    cfg = np.zeros(len(names))
    for n, v in zip(model.joint_names, q):
        cfg[names.index(n)] = v
    cfg[names.index("upper_arm_extension")] = upper_mm * 1e-3
    cfg[names.index("forearm_extension")] = fore_mm * 1e-3
    urdf.update_cfg(cfg)
    t = urdf.get_transform("handle")  # yourdfpy's FK of the drawn URDF vs pinocchio's of the model
    assert np.allclose(t[:3, 3], model.ee_pos_m, atol=1e-9)
    assert np.allclose(t[:3, :3], model.ee_rot, atol=1e-9)


def test_scene_nodes_hold_both_robots_links(panda):
    from exoframe.view.scene import TeleopScene

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        scene = TeleopScene(server, panda.urdf_path, panda.joint_names, [([0.5, 0.0, 0.3], [0.02, 0.3, 0.3],
                                                                          [0.0, 0.0, 0.0])])
        nodes = {h.name.rsplit("/", 1)[-1] for h in scene.exo._joint_frames + scene.slave._joint_frames}
        assert {"link_3", "upper_arm_slider", "forearm_slider", "handle"} <= nodes
        assert {"panda_link1", "panda_link7", "panda_hand"} <= nodes
        f = ViewFrame(panda.n_dof)
        f.arm_lengths_mm[:] = (339.0, 256.0)
        f.q_r_rad[:] = panda.q_start_rad
        f.wrench_n[:] = (3.0, 0.0, 4.0, 0.0, 0.0, 0.0)
        f.ee_r_pos_m[:] = (0.3, 0.0, 0.5)
        scene.show(f)
        # the arrow: from the end-effector along F, 1 cm per N
        assert np.allclose(scene.wrench.points[0, 1] - scene.wrench.points[0, 0], [0.03, 0.0, 0.04], atol=1e-6)
        assert scene.wrench.visible
    finally:
        server.stop()


def test_force_colour_runs_green_to_red():
    assert force_colour(0.0) == (0, 255, 40)
    assert force_colour(15.0) == (255, 255, 40)
    assert force_colour(100.0) == (255, 0, 40)


def test_feed_carries_the_stations_records():
    """The loop's process publishes through the shared block; the view's side reads what the stations hold."""
    from pathlib import Path

    from exoframe.profile import load_profile
    from exoframe.runtime import RunOptions, build_session
    from exoframe.view.feed import FeedBlock, FeedLayout, FeedReader, FeedWriter

    pytest.importorskip("exoframe_pybullet")
    prof = load_profile(Path(__file__).resolve().parents[2] / "profiles" / "demo.toml")
    s = build_session(prof, RunOptions(duration_s=0.2, rate_hz=500.0))
    layout = FeedLayout(s.slave.n)
    block = FeedBlock(layout.nbytes)
    writer, reader = FeedWriter(s, block.buffer, layout), FeedReader(block.buffer, layout)
    f = ViewFrame(s.slave.n)
    assert not reader.read(f)  # nothing published yet: the frame stays as it was
    s.run(after_tick=writer.after_tick)
    assert writer.every == 2 and writer.published == 50  # 500 Hz: every 2nd tick, at most 250 Hz
    assert reader.read(f)
    # the last publication was after tick 98 (0-based): the stations moved on by one tick since
    writer.publish()
    assert reader.read(f)
    assert np.array_equal(f.q_h_rad, s.master.state.q_rad) and np.array_equal(f.q_r_rad, s.slave.state.q_rad)
    assert np.array_equal(f.target_pos_m, s.slave.result.target_pos_m)
    assert np.array_equal(f.target_quat_xyzw, s.slave.result.target_quat_xyzw)
    assert np.array_equal(f.ee_r_pos_m, s.slave.state.ee_pos_m)
    assert np.array_equal(f.wrench_n, s.slave.state.wrench_n, equal_nan=True)
    assert f.t_s == s.master.t and f.alpha == s.master.fout.alpha
    assert tuple(f.arm_lengths_mm) == (339.0, 256.0)
    assert f.ticks == 100 and f.engaged and not f.estop_active and f.fault_lines == ()
    assert f.tick_compute_us == pytest.approx(float(np.median(s.loop.stats.compute_us[:100])))
    f.q_h_rad[0] += 1.0  # a copy, not a view: the picture never writes into a station
    assert f.q_h_rad[0] != s.master.state.q_rad[0]
    # an e-stop (the view's path) and a fault reach the panel's text; only then is the text rewritten
    s.estop.trigger("view", s.clock.now())
    s.faults_slave.raise_fault(s.clock.now(), "watchdog", "stale_master", "test")
    writer.publish()
    assert reader.read(f)
    assert f.estop_active and f.estop_source == "view"
    assert "master estop:view estop" in f.fault_lines and "slave watchdog stale_master" in f.fault_lines


@pytest.mark.parametrize("argv, words", [
    (["--view-host", "0.0.0.0"], "--view-host needs --view"),
    (["--view", "70000"], "0 (any free port) or 1..65535"),
    (["--view", "--role", "master", "--link", "zenoh"], "in-process run"),
])
def test_bad_view_flags_are_refused_before_anything_starts(tmp_path, capsys, argv, words):
    from pathlib import Path

    from exoframe.cli.main import main

    demo = str(Path(__file__).resolve().parents[2] / "profiles" / "demo.toml")
    code = main(["run", "--profile", demo, "--out", str(tmp_path / "o"), *argv])
    assert code == 2 and words in capsys.readouterr().err
    assert not (tmp_path / "o").exists()  # refused before the output directory or any plugin


def test_view_host_other_than_loopback_warns(capsys):
    import argparse

    from exoframe.cli.run_cmd import _view_args

    ns = argparse.Namespace(view=0, view_host="0.0.0.0", role="both", link="inprocess")
    assert _view_args(ns) == (0, "0.0.0.0")
    assert "can e-stop it" in capsys.readouterr().err
    assert _view_args(argparse.Namespace(view=8080, view_host=None, role="both", link="inprocess")) == (8080,
                                                                                                     "127.0.0.1")


def test_fast_poser_puts_every_frame_where_viser_urdf_puts_it(panda):
    """The closed-form joint poses equal ViserUrdf.update_cfg's (yourdfpy's forward kinematics), both robots."""
    from exoframe.view.scene import TeleopScene

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        scene = TeleopScene(server, panda.urdf_path, panda.joint_names)
        rng = np.random.default_rng(7)
        for poser in (scene._exo_poser, scene._slave_poser):
            assert poser.joints, "no movable joint found: the fast path is not exercised"
            n = len(poser.urdf.get_actuated_joint_names())
            frames = poser.urdf._joint_frames
            poser.update(np.zeros(n))  # the first update: update_cfg, fixed joints too
            yu = poser.urdf._urdf  # the yourdfpy model: its forward kinematics is the reference
            for _ in range(3):
                cfg = rng.uniform(-1.0, 1.0, n) * 0.3
                poser.update(cfg)
                yu.update_cfg(cfg)
                for joint, f in zip(poser.urdf._joint_map_values, frames):
                    t = yu.get_transform(joint.child, joint.parent)
                    want = viser.transforms.SO3.from_matrix(t[:3, :3]).wxyz
                    same_rot = np.allclose(f.wxyz, want, atol=1e-9) or np.allclose(f.wxyz, -want, atol=1e-9)
                    assert same_rot and np.allclose(f.position, t[:3, 3], atol=1e-12), joint.name
    finally:
        server.stop()
