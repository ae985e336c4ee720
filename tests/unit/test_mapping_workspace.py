"""Workspace mapping (Fig. 7): base rotation/offset/scale in closed form, clutch re-latch without a jump."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("exoframe_pybullet")
from scipy.spatial.transform import Rotation

from exoframe.builtin.workspace import WorkspaceMapping
from exoframe.kinds.mapping import MappingContext, MappingResult
from exoframe.kinds.slave import SlaveState
from exoframe.messages import MasterSample
from exoframe.testing import check_mapping

DT = 0.002


def state_of(slave):
    st = SlaveState(slave.n_dof)
    slave.read(st)
    return st


def smp(pos, quat=(0, 0, 0, 1)):
    s = MasterSample()
    s.ee_pos_m[:] = pos
    s.ee_quat_xyzw[:] = quat
    return s


def make(slave, scale=1.0, **cfg):
    return WorkspaceMapping(WorkspaceMapping.Config(**cfg), MappingContext(slave=slave, scale=scale, dt_s=DT))


def test_absolute_map_is_rotation_offset_scale(panda):
    m = make(panda, scale=1.5, master_to_slave_rpy_rad=[0, 0, math.pi / 2], offset_m=[0.4, 0.0, 0.3],
             index_on_engage=False, orientation="off")
    st = state_of(panda)
    p_h = np.array([0.02, -0.04, 0.05])
    m.reset(smp(p_h), st)
    res = MappingResult(7)
    m.map(smp(p_h), st, res)
    expected = np.array([0.4, 0.0, 0.3]) + 1.5 * Rotation.from_euler("z", math.pi / 2).apply(p_h)
    assert np.allclose(res.target_pos_m, expected, atol=1e-12)


def test_no_jump_at_engage(panda):
    m = make(panda, master_to_slave_rpy_rad=[0.1, 0.2, 0.3], offset_m=[0.5, 0.1, 0.2], orientation="absolute",
             tool_offset_rpy_rad=[math.pi, 0, 0])
    out = check_mapping(m, smp([0.3, 0.2, 0.1], Rotation.from_euler("xyz", [0.4, 0.1, 0.2]).as_quat()),
                        state_of(panda))
    assert out["jump_rad"] < 1e-9


@pytest.mark.parametrize("orientation", ["relative", "absolute", "off"])
def test_clutch_release_and_reengage_keeps_the_target_continuous(panda, orientation):
    """Move, release the clutch, move the hand far while released, re-engage: the slave target right after
    re-engage equals the target just before release (the slave holds meanwhile), then follows the hand's
    motion since re-engage."""
    m = make(panda, scale=2.0, orientation=orientation)
    st = state_of(panda)
    res = MappingResult(7)
    h = np.array([0.3, 0.0, 0.4])
    R_h = Rotation.identity()
    m.reset(smp(h, R_h.as_quat()), st)
    for k in range(50):  # engaged: move 5 cm and rotate a little
        h = h + np.array([0.001, 0.0, 0.0])
        R_h = Rotation.from_rotvec([0.0, 0.0, 0.002]) * R_h
        m.map(smp(h, R_h.as_quat()), st, res)
        st.q_rad[:] = res.q_rad  # an ideal slave
    before_pos = res.target_pos_m.copy()
    before_quat = res.target_quat_xyzw.copy()
    assert before_pos[0] > 0.1 + 0.3  # it moved 2 x 5 cm from the start
    # released: the operator moves the hand 20 cm and turns it; nothing is mapped (the station holds)
    h = h + np.array([-0.2, 0.1, 0.05])
    R_h = Rotation.from_rotvec([0.3, -0.2, 0.5]) * R_h
    m.reset(smp(h, R_h.as_quat()), st)  # re-engage
    m.map(smp(h, R_h.as_quat()), st, res)
    assert np.linalg.norm(res.target_pos_m - before_pos) < 2e-5
    assert (Rotation.from_quat(res.target_quat_xyzw).inv() * Rotation.from_quat(before_quat)).magnitude() < 2e-4
    # and motion after re-engage is scaled from the new reference
    m.map(smp(h + [0.0, 0.01, 0.0], R_h.as_quat()), st, res)
    assert np.allclose(res.target_pos_m - before_pos, [0.0, 0.02, 0.0], atol=3e-5)
    assert m.latch_count == 2
