"""placo QP IK mapping: same eq. (5) target as scaled-pose, limits as hard constraints, tracking in pybullet."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("exoframe_pybullet")
from exoframe.builtin.scaled_pose import ScaledPoseMapping
from exoframe.exo.figure_eight import FigureEight
from exoframe.kinds.mapping import MappingContext, MappingResult
from exoframe.kinds.slave import SlaveContext, SlaveState
from exoframe.messages import MasterSample
from exoframe.testing import check_mapping
from exoframe_placo.mapping import PlacoIKMapping
from exoframe_pybullet.slave import PybulletSlave

DT = 0.002


def slave(robot="panda"):
    s = PybulletSlave(PybulletSlave.Config(robot=robot), SlaveContext(dt_s=DT))
    s.start()
    return s


def make(s, cls=PlacoIKMapping, **cfg):
    return cls(cls.Config(**cfg), MappingContext(slave=s, scale=1.0, dt_s=DT))


def state(s):
    st = SlaveState(s.n_dof)
    s.read(st)
    return st


def engaged(s):
    """(slave state, placo mapping, sample, result): the mapping engaged with the hand at (0.3, 0, 0.4) m."""
    st, m, smp = state(s), make(s), MasterSample()
    smp.ee_pos_m[:] = [0.3, 0.0, 0.4]
    m.reset(smp, st)
    return st, m, smp, MappingResult(s.n_dof)


def test_no_jump_at_engage():
    s = slave()
    try:
        assert check_mapping(make(s), MasterSample(), state(s))["jump_rad"] < 1e-6
    finally:
        s.close()


def test_placo_mapping_conforms():
    out = check_mapping(lambda ctx: PlacoIKMapping(PlacoIKMapping.Config(), ctx),
                        lambda ctx: PybulletSlave(PybulletSlave.Config(), ctx))
    assert out["jump_rad"] < 1e-6 and out["tracking_error_m"] < 2e-3


@pytest.mark.parametrize("robot", ["panda", "xarm"])
def test_figure_eight_tracks_within_1mm_and_agrees_with_newton(robot):
    s = slave(robot)
    try:
        st, m, smp, res = engaged(s)
        nr = make(s, ScaledPoseMapping)
        nr.reset(smp, st)
        res_nr = MappingResult(s.n_dof)
        fe = FigureEight(np.array([0.3, 0.0, 0.4]), 0.1, 0.5, "yz", 0.5)
        pos, vel = np.zeros(3), np.zeros(3)
        err = []
        for k in range(int(2.0 / DT)):
            fe.sample(k * DT, pos, vel)
            smp.ee_pos_m[:] = pos
            m.map(smp, st, res)
            nr.map(smp, st, res_nr)
            assert np.allclose(res.target_pos_m, res_nr.target_pos_m, atol=1e-12)  # the same eq. (5) target
            s.command(res.q_rad, res.dq_rad_s)
            s.step()
            s.read(st)
            err.append(np.linalg.norm(st.ee_pos_m - res.target_pos_m))
        err = np.array(err)
        assert math.sqrt((err ** 2).mean()) <= 1e-3 and err.max() <= 3e-3
    finally:
        s.close()


def test_velocity_limit_is_a_hard_constraint():
    s = slave()
    try:
        st = state(s)
        m = make(s)
        smp = MasterSample()
        m.reset(smp, st)
        res = MappingResult(7)
        smp.ee_pos_m[:] = [0.0, 0.3, -0.1]  # a 30 cm step: must be spread over many ticks
        q_prev = st.q_rad.copy()
        for _ in range(5):
            m.map(smp, st, res)
            assert (np.abs(res.q_rad - q_prev) <= s.dq_max_rad_s * DT + 1e-9).all()
            assert (res.q_rad >= s.q_min_rad - 1e-9).all() and (res.q_rad <= s.q_max_rad + 1e-9).all()
            q_prev = res.q_rad.copy()
        assert not res.reached and res.residual_m > 0.2
    finally:
        s.close()


def test_joint_target_is_placos_solution_every_tick():
    """The joint target is placo's configuration for the arm's joints after every solve (placo may move
    its state buffer during a solve, so a view held across ticks would read freed memory)."""
    s = slave()
    try:
        st, m, smp, res = engaged(s)
        for k in range(50):
            smp.ee_pos_m[:] = [0.3, 0.02 * math.sin(k * 0.1), 0.4 + 0.01 * k / 50]
            m.map(smp, st, res)
            np.testing.assert_array_equal(res.q_rad, m._robot.state.q[m._q_idx])
        assert res.residual_m < 1e-3
    finally:
        s.close()


class _NaNState:
    """Stands in for placo's robot for one read of ``state.q``: a solve that produced NaN."""

    def __init__(self, robot):
        self._robot = robot

    @property
    def state(self):
        class _S:
            q = np.full(len(self._robot.state.q), np.nan)
        return _S()

    def __getattr__(self, name):
        return getattr(self._robot, name)


def test_a_non_finite_solution_never_reaches_the_slave():
    s = slave()
    try:
        st, m, smp, res = engaged(s)
        m.map(smp, st, res)
        q_before = res.q_rad.copy()
        real = m._robot
        m._robot = _NaNState(real)
        smp.ee_pos_m[:] = [0.3, 0.01, 0.4]
        m.map(smp, st, res)
        m._robot = real
        np.testing.assert_array_equal(res.q_rad, q_before)  # stays at the previous target
        assert (res.dq_rad_s == 0).all() and not res.reached
        # the residual is where it stays against the new target (1 cm away), finite
        assert math.isfinite(res.residual_m) and res.residual_m == pytest.approx(0.01, abs=2e-3)
        np.testing.assert_allclose(real.state.q[m._q_idx], q_before, atol=0)  # placo's state restored too
        for _ in range(20):  # and the next ticks solve again (a 1 cm step takes a few, velocity-limited)
            m.map(smp, st, res)
        assert np.isfinite(res.q_rad).all() and res.residual_m < 1e-3
    finally:
        s.close()
