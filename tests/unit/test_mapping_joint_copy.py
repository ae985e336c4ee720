"""Joint-space mapping: map, signs, offsets, relative latch, limits and the FK of the target."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("exoframe_pybullet")
from exoframe.builtin.joint_copy import JointCopyMapping
from exoframe.kinds.mapping import MappingContext, MappingResult
from exoframe.kinds.slave import SlaveState
from exoframe.messages import MasterSample

DT = 0.002


def make(slave, **cfg):
    return JointCopyMapping(JointCopyMapping.Config(**cfg), MappingContext(slave=slave, scale=1.0, dt_s=DT))


def state(slave):
    st = SlaveState(slave.n_dof)
    slave.read(st)
    return st


def test_absolute_copy_with_map_signs_offsets(panda):
    jm = [6, 5, 4, 3, 2, 1, 0]
    signs = [1, -1, 1, -1, 1, -1, 1]
    off = [0.0, 0.1, 0.0, -1.5, 0.0, 1.5, 0.0]
    m = make(panda, joint_map=jm, signs=signs, offsets_rad=off, relative=False)
    s = MasterSample()
    s.q_rad[:] = [0.05, 0.1, -0.1, 0.2, 0.3, -0.2, 0.1]
    st = state(panda)
    m.reset(s, st)
    res = MappingResult(7)
    m.map(s, st, res)
    expected = np.array(signs) * s.q_rad[jm] + off
    assert np.allclose(res.q_rad, expected)
    assert res.reached
    # the reported target pose is the slave's FK of the joint target (checked with pybullet)
    for j, q in zip(panda._joint_idx, res.q_rad):
        panda._p.resetJointState(panda.body_id, j, q, physicsClientId=panda.client_id)
    st2 = state(panda)
    assert np.allclose(st2.ee_pos_m, res.target_pos_m, atol=1e-7)
    for j, q in zip(panda._joint_idx, panda.q_start_rad):
        panda._p.resetJointState(panda.body_id, j, q, physicsClientId=panda.client_id)


def test_relative_copy_starts_at_the_slave_and_clips_at_limits(panda):
    m = make(panda)
    s = MasterSample()
    s.q_rad[:] = 0.3
    st = state(panda)
    m.reset(s, st)
    res = MappingResult(7)
    m.map(s, st, res)
    assert np.allclose(res.q_rad, st.q_rad)  # no jump
    s.q_rad[3] += 3.0  # joint 4 would pass its upper limit (0 rad)
    m.map(s, st, res)
    assert res.q_rad[3] == pytest.approx(panda.q_max_rad[3])
    assert not res.reached
    assert res.residual_rad == pytest.approx(st.q_rad[3] + 3.0 - panda.q_max_rad[3])


def test_bad_config_names_the_problem(panda):
    with pytest.raises(ValueError, match="joint_map has 3 entries; the slave has 7"):
        make(panda, joint_map=[0, 1, 2])
    with pytest.raises(ValueError, match=r"signs must be \+1 or -1"):
        make(panda, signs=[1, 1, 1, 2, 1, 1, 1])
    with pytest.raises(ValueError, match="not master joints"):
        make(panda, joint_map=[0, 1, 2, 3, 4, 5, 9])
