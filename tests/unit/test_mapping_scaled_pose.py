"""Scaled-pose mapping (eq. 5): closed-form targets, no jump at engage, IK checked with pybullet's FK."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("exoframe_pybullet")
from scipy.spatial.transform import Rotation  # independent rotation algebra

from exoframe.builtin.scaled_pose import ScaledPoseMapping
from exoframe.kinds.mapping import MappingContext, MappingResult
from exoframe.kinds.slave import SlaveContext, SlaveState
from exoframe.messages import MasterSample
from exoframe.testing import check_mapping
from exoframe_pybullet.slave import PybulletSlave

DT = 0.002


def pybullet_fk(slave, q):
    """End-effector position and rotation from pybullet (a second kinematics implementation)."""
    p = slave._p
    for j, qj in zip(slave._joint_idx, q):
        p.resetJointState(slave.body_id, j, qj, physicsClientId=slave.client_id)
    st = SlaveState(slave.n_dof)
    slave.read(st)
    for j, qj in zip(slave._joint_idx, slave.q_start_rad):
        p.resetJointState(slave.body_id, j, qj, physicsClientId=slave.client_id)
    return st.ee_pos_m.copy(), Rotation.from_quat(st.ee_quat_xyzw)


def start_state(slave):
    st = SlaveState(slave.n_dof)
    slave.read(st)
    return st


def sample_at(pos, quat_xyzw=(0, 0, 0, 1)):
    s = MasterSample()
    s.ee_pos_m[:] = pos
    s.ee_quat_xyzw[:] = quat_xyzw
    return s


def make_mapping(slave, scale=1.0, **cfg):
    return ScaledPoseMapping(ScaledPoseMapping.Config(**cfg), MappingContext(slave=slave, scale=scale, dt_s=DT))


def test_no_jump_at_engage(panda):
    m = make_mapping(panda, scale=2.0)
    st = start_state(panda)
    q0 = Rotation.from_euler("xyz", [0.3, -0.2, 0.5]).as_quat()
    out = check_mapping(m, sample_at([0.1, 0.2, 0.3], q0), st)
    assert out["jump_rad"] < 1e-9


def test_position_follows_eq5_with_scale_and_base_rotation(panda):
    yaw = math.pi / 2
    m = make_mapping(panda, scale=2.0, master_to_slave_rpy_rad=[0.0, 0.0, yaw])
    st = start_state(panda)
    h0 = np.array([0.1, -0.05, 0.2])
    m.reset(sample_at(h0), st)
    p_r0, R_r0 = pybullet_fk(panda, st.q_rad)
    res = MappingResult(7)
    d = np.array([0.01, 0.02, -0.015])
    m.map(sample_at(h0 + d), st, res)
    expected = p_r0 + 2.0 * Rotation.from_euler("z", yaw).apply(d)
    assert np.allclose(res.target_pos_m, expected, atol=1e-9)
    assert res.reached
    p, R = pybullet_fk(panda, res.q_rad)
    assert np.linalg.norm(p - expected) < 2e-5
    # orientation unchanged (the master did not rotate)
    assert (R * R_r0.inv()).magnitude() < 2e-4


def test_orientation_passes_through_relative_to_reference(panda):
    m = make_mapping(panda, master_to_slave_rpy_rad=[0.0, 0.0, 0.4])
    st = start_state(panda)
    R_h0 = Rotation.from_euler("xyz", [0.2, 0.1, -0.3])
    m.reset(sample_at([0, 0, 0], R_h0.as_quat()), st)
    _, R_r0 = pybullet_fk(panda, st.q_rad)
    dR = Rotation.from_rotvec([0.05, -0.08, 0.1])  # master rotation in the master base frame
    res = MappingResult(7)
    m.map(sample_at([0, 0, 0], (dR * R_h0).as_quat()), st, res)
    R_ms = Rotation.from_euler("z", 0.4)
    expected = R_ms * dR * R_ms.inv() * R_r0
    got = Rotation.from_quat(res.target_quat_xyzw)
    assert (got * expected.inv()).magnitude() < 1e-9
    _, R = pybullet_fk(panda, res.q_rad)
    assert (R * expected.inv()).magnitude() < 2e-4


def test_orientation_off_keeps_the_reference_orientation(panda):
    m = make_mapping(panda, orientation=False)
    st = start_state(panda)
    m.reset(sample_at([0, 0, 0]), st)
    _, R_r0 = pybullet_fk(panda, st.q_rad)
    res = MappingResult(7)
    m.map(sample_at([0.01, 0, 0], Rotation.from_rotvec([0.3, 0, 0]).as_quat()), st, res)
    assert (Rotation.from_quat(res.target_quat_xyzw) * R_r0.inv()).magnitude() < 1e-9


def test_unreachable_target_gives_best_effort_and_flag(panda):
    m = make_mapping(panda, max_iter=30)
    st = start_state(panda)
    m.reset(sample_at([0, 0, 0]), st)
    res = MappingResult(7)
    m.map(sample_at([2.0, 0, 0]), st, res)  # 2 m forward: far outside the Panda's ~0.85 m reach
    assert not res.reached
    assert np.isfinite(res.q_rad).all() and np.isfinite(res.dq_rad_s).all()
    assert (res.q_rad >= panda.q_min_rad - 1e-12).all() and (res.q_rad <= panda.q_max_rad + 1e-12).all()
    p, _ = pybullet_fk(panda, res.q_rad)
    # the best effort moved toward the target and reports its true remaining distance
    assert p[0] > st.ee_pos_m[0] + 0.1
    assert res.residual_m == pytest.approx(np.linalg.norm(p - res.target_pos_m), rel=1e-6)


def test_figure_eight_through_the_mapping_tracks_within_1mm(panda):
    """The slave (real pybullet physics) reproduces a 0.1 m, 0.5 Hz figure-eight of the hand."""
    from exoframe.exo.figure_eight import FigureEight

    s = PybulletSlave(PybulletSlave.Config(), SlaveContext(dt_s=DT))
    s.start()
    try:
        st = start_state(s)
        m = make_mapping(s)
        fe = FigureEight(np.array([0.3, 0.0, 0.4]), 0.1, 0.5, "yz", 0.5)
        pos, vel = np.zeros(3), np.zeros(3)
        smp = sample_at([0.3, 0.0, 0.4])
        m.reset(smp, st)
        res = MappingResult(7)
        err, ys = [], []
        for k in range(int(2.5 / DT)):
            fe.sample(k * DT, pos, vel)
            smp.ee_pos_m[:] = pos
            m.map(smp, st, res)
            s.command(res.q_rad, res.dq_rad_s)
            s.step()
            s.read(st)
            err.append(np.linalg.norm(st.ee_pos_m - res.target_pos_m))
            ys.append(st.ee_pos_m[1])
            assert res.reached
        err = np.array(err)
        assert math.sqrt((err ** 2).mean()) <= 1e-3
        assert err.max() <= 3e-3
        # and the slave really drew the figure: 0.1 m wide in y
        assert np.ptp(ys) == pytest.approx(0.1, abs=2e-3)
    finally:
        s.close()
