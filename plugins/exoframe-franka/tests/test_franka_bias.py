"""Franka slave, the real libfranka path against a stand-in robot object (the real pylibfranka cannot run here):
the start-up bias of O_F_ext_hat_K is taken off, and the configured collision behaviour is what the robot got."""

from __future__ import annotations

import time
import types

import numpy as np
import pytest

from exoframe.exceptions import StartupError
from exoframe.kinds.slave import SlaveContext, SlaveState
from exoframe_franka import panda_limits as L
from exoframe_franka import slave as franka_slave
from exoframe_franka.slave import FrankaSlave

DT = 0.002
PLANTED_N = np.array([5.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # the estimate's offset on a still, unloaded arm


class _State:
    def __init__(self, rng, moving: bool):
        self.q = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
        self.dq = [0.05 if moving else 0.0] + [0.0] * 6
        # the offset plus the estimate's noise (a few tenths of a newton, zero mean)
        self.O_F_ext_hat_K = list(PLANTED_N + rng.normal(0.0, 0.2, 6))


class StandInRobot:
    """What the plugin calls on a ``pylibfranka.Robot``: records the collision behaviour it is given."""

    def __init__(self, address, rt, moving=False):
        self.address, self.collision, self.moving = address, None, moving
        self.rng = np.random.default_rng(0)
        self.written = 0

    def automatic_error_recovery(self):
        pass

    def set_collision_behavior(self, lt, ut, lf, uf):
        self.collision = {"lower_torque_nm": list(lt), "upper_torque_nm": list(ut), "lower_wrench": list(lf),
                          "upper_wrench": list(uf)}

    def read_once(self):
        return _State(self.rng, self.moving)

    def load_model(self):
        return types.SimpleNamespace(coriolis=lambda s: [0.0] * 7)

    def start_torque_control(self):
        robot = self

        class Ctrl:
            def readOnce(self):
                time.sleep(L.CYCLE_S)
                return robot.read_once(), L.CYCLE_S

            def writeOnce(self, cmd):
                robot.written += 1

        return Ctrl()


def _stand_in_module(moving=False):
    box = {}

    def robot(address, rt):
        box["robot"] = StandInRobot(address, rt, moving)
        return box["robot"]

    mod = types.SimpleNamespace(Robot=robot, RealtimeConfig=types.SimpleNamespace(kEnforce=1, kIgnore=0),
                                Torques=lambda t: t, JointPositions=lambda q: q,
                                ControllerMode=types.SimpleNamespace(JointImpedance=0))
    return mod, box


def _start(monkeypatch, moving=False, **cfg):
    mod, box = _stand_in_module(moving)
    monkeypatch.setattr(franka_slave, "import_pylibfranka", lambda: mod)
    s = FrankaSlave(FrankaSlave.Config(robot_ip="192.0.2.1", realtime="ignore", **cfg), SlaveContext(dt_s=DT))
    s.start()
    return s, box["robot"]


def test_a_planted_5_n_offset_is_taken_off(monkeypatch):
    s, robot = _start(monkeypatch)
    try:
        rec = s.bias_record
        assert rec["samples"] == 500 and rec["window_s"] == pytest.approx(0.5)
        assert np.allclose(rec["bias"], PLANTED_N, atol=0.05)  # 500 samples of 0.2 N noise: ~0.01 N of error
        st = SlaveState(7)
        deadline = time.monotonic() + 5.0
        while robot.written < 20 and time.monotonic() < deadline:  # the 1 kHz loop is running on the stand-in
            time.sleep(0.01)
        assert robot.written >= 20
        s.read(st)
        assert abs(st.wrench_n[0]) < 1.0  # 5 N without the bias removal
        assert np.all(np.abs(st.wrench_n) < 1.0)
    finally:
        s.close()


def test_without_the_window_the_offset_stays(monkeypatch):
    s, _ = _start(monkeypatch, bias_window_s=0.0)
    try:
        st = SlaveState(7)
        s.read(st)
        assert st.wrench_n[0] == pytest.approx(-5.0, abs=1.0)  # on the robot: libfranka's sign negated
    finally:
        s.close()


def test_a_moving_robot_refuses_the_bias_window(monkeypatch):
    with pytest.raises(StartupError, match="moved during the 0.5 s wrench-bias window"):
        _start(monkeypatch, moving=True)


def test_the_collision_behaviour_read_back_sits_above_exoframes_reflex(monkeypatch):
    s, robot = _start(monkeypatch)
    try:
        assert robot.collision == s.collision_behavior
        up = robot.collision["upper_wrench"]
        assert min(up[:3]) > L.EXOFRAME_REFLEX_FORCE_N and min(up[3:]) > L.EXOFRAME_REFLEX_MOMENT_NM
        # above the forces the C0-C3 strategies produce (docs/control.md: sustained presses up to 23 N,
        # first touches up to 52 N)
        assert min(up[:3]) > 52.0
        assert all(a <= b for a, b in zip(robot.collision["lower_torque_nm"], robot.collision["upper_torque_nm"]))
        assert all(u <= lim for u, lim in zip(robot.collision["upper_torque_nm"], L.TAU_MAX_NM))
    finally:
        s.close()


def test_thresholds_below_the_reflex_are_refused():
    with pytest.raises(ValueError, match="above exoframe's contact reflex"):
        FrankaSlave.Config(upper_force_thresholds_n=[20.0] * 6, lower_force_thresholds_n=[10.0] * 6)
