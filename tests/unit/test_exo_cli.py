"""``exoframe exo urdf|fk|gravity``: exported URDF loads in pinocchio and pybullet and agrees with the model."""

import argparse
import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from exoframe.cli import exo_cmd
from exoframe.exo import dh
from exoframe.exo.geometry import JOINT_NAMES

DEMO = str(Path(__file__).resolve().parents[2] / "profiles" / "demo.toml")
Q = [0.35, 0.15, -0.2, 1.4, 0.3, -0.2, 0.1]


def _run(argv):
    parser = argparse.ArgumentParser()
    exo_cmd.add_parser(parser.add_subparsers())
    args = parser.parse_args(argv)
    return args.func(args)


def test_urdf_export_bakes_lengths_and_matches_dh(tmp_path):
    out = tmp_path / "exo.urdf"
    assert _run(["exo", "urdf", "--upper-arm-mm", "310", "--forearm-mm", "270", "-o", str(out)]) == 0
    text = out.read_text()
    assert 'name="upper_arm_extension" type="fixed"' in text and "prismatic\">" not in text.split("scapula_tilt")[1]
    model = pin.buildModelFromUrdf(str(out))
    assert model.nq == 13  # 6 passive + 7 actuated; the extensions are fixed
    data = model.createData()
    q = np.zeros(model.nq)
    for name, v in zip(JOINT_NAMES, Q):
        q[model.joints[model.getJointId(name)].idx_q] = v
    pin.framesForwardKinematics(model, data, q)
    np.testing.assert_allclose(data.oMf[model.getFrameId("handle")].homogeneous, dh.fk_dh(Q, 0.310, 0.270),
                               atol=1e-12)


def test_urdf_export_loads_in_pybullet(tmp_path):
    pybullet = pytest.importorskip("pybullet")
    out = tmp_path / "exo.urdf"
    assert _run(["exo", "urdf", "--upper-arm-mm", "339", "--forearm-mm", "256", "--fix-passive",
                 "-o", str(out)]) == 0
    cid = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(out), useFixedBase=True, physicsClientId=cid)
        names = [pybullet.getJointInfo(body, j, physicsClientId=cid)[1].decode()
                 for j in range(pybullet.getNumJoints(body, physicsClientId=cid))]
        movable = [n for j, n in enumerate(names)
                   if pybullet.getJointInfo(body, j, physicsClientId=cid)[2] != pybullet.JOINT_FIXED]
        assert movable == list(JOINT_NAMES)
    finally:
        pybullet.disconnect(cid)


def test_urdf_export_refuses_out_of_range(tmp_path, capsys):
    out = tmp_path / "x.urdf"
    assert _run(["exo", "urdf", "--upper-arm-mm", "400", "--forearm-mm", "256", "-o", str(out)]) == 2
    assert "280-380 mm" in capsys.readouterr().err and not out.exists()


def test_fk_json_matches_dh(capsys):
    assert _run(["exo", "fk", "--upper-arm-mm", "339", "--forearm-mm", "256", "--q",
                 ",".join(map(str, Q)), "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(rec["pose"], dh.pose6_dh(Q, 0.339, 0.256), atol=1e-9)


def test_fk_uses_the_profile_lengths(capsys):
    assert _run(["exo", "fk", "--profile", DEMO, "--q=0,0,0,0,0,0,0", "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["position_m"][2] == pytest.approx(-(0.339 + 0.256 + dh.HAND_M))


def test_gravity_keyed_by_joint_name_matches_the_exported_urdf(tmp_path, capsys):
    assert _run(["exo", "gravity", "--upper-arm-mm", "339", "--forearm-mm", "256", "--q",
                 ",".join(map(str, Q)), "--json"]) == 0
    g = json.loads(capsys.readouterr().out)["gravity_nm"]
    assert list(g) == list(JOINT_NAMES)
    out = tmp_path / "exo.urdf"
    _run(["exo", "urdf", "--upper-arm-mm", "339", "--forearm-mm", "256", "-o", str(out)])
    capsys.readouterr()
    model = pin.buildModelFromUrdf(str(out))
    q = np.zeros(model.nq)
    for name, v in zip(JOINT_NAMES, Q):
        q[model.joints[model.getJointId(name)].idx_q] = v
    g_ref = pin.computeGeneralizedGravity(model, model.createData(), q)
    for name in JOINT_NAMES:
        assert g[name] == pytest.approx(g_ref[model.joints[model.getJointId(name)].idx_v], abs=1e-9)


def test_bad_q_is_a_clear_error(capsys):
    assert _run(["exo", "fk", "--upper-arm-mm", "339", "--forearm-mm", "256", "--q", "1,2,3"]) == 2
    assert "expected 7" in capsys.readouterr().err
    assert _run(["exo", "gravity", "--q", "0,0,0,0,0,0,0"]) == 2
    assert "--profile" in capsys.readouterr().err
