"""exoframe.testing.check_impedance_slave can fail: it is fed MuJoCo slaves with one deliberate fault each and
must name the broken check (as tests/unit/test_testing_kit.py does for the other kits)."""

from __future__ import annotations

import numpy as np
import pytest
from exoframe_mujoco.impedance_drive import MujocoImpedanceDrive
from exoframe_mujoco.slave import MujocoSlave

from exoframe.exceptions import ConformanceError
from exoframe.testing import check_impedance_slave


def push_at_hand(slave, force_n):
    """``force_n`` at the end-effector body's origin (``xfrc_applied`` acts at its centre of mass)."""
    d, ee = slave.data, slave.impedance_drive.ee_body
    d.xfrc_applied[ee, :3] = force_n
    d.xfrc_applied[ee, 3:] = np.cross(d.xpos[ee] - d.xipos[ee], force_n)


class NoGravityDrive(MujocoImpedanceDrive):
    """Compensates only the joint damping, not MuJoCo's bias (gravity + Coriolis)."""

    def measure(self):
        super().measure()
        self.bias -= self._qfrc_bias


class BoostDrive(MujocoImpedanceDrive):
    """Adds an unclamped joint-space boost (20 N m/rad) after the law when a joint lags its target by 0.2 rad:
    quiet in a push or on a wall, a torque jump past the limits on a step."""

    def solve(self):
        tau = super().solve()
        err = self.q_target - self.q
        if np.max(np.abs(err)) > 0.2:
            tau += 20.0 * err
        return tau


class Broken(MujocoSlave):
    drive_class = MujocoImpedanceDrive

    def start(self):
        super().start()
        self._drive.__class__ = self.drive_class  # the same state, one method changed


class NoGravity(Broken):
    drive_class = NoGravityDrive


class Boost(Broken):
    drive_class = BoostDrive


class WrenchOnEnvironment(MujocoSlave):
    """Reports the wrench the robot applies to the environment (libfranka's O_F_ext_hat_K sign), not the one on
    the robot."""

    def read(self, state):
        super().read(state)
        state.wrench_n *= -1.0


class PositionMode(MujocoSlave):
    """Runs the position servo: no impedance drive at all."""


def _factory(cls, mode="impedance"):
    return lambda ctx: cls(cls.Config(control_mode=mode), ctx)


@pytest.mark.parametrize("cls, mode, words", [
    (NoGravity, "impedance", "static 10.0 N push"),
    (Boost, "impedance", "on a 0.3 rad joint step a torque"),
    (WrenchOnEnvironment, "impedance", "pushing into a wall"),
    (PositionMode, "position", "impedance_drive must be"),
])
def test_check_impedance_slave_names_the_broken_part(cls, mode, words):
    with pytest.raises(ConformanceError, match=words) as err:
        check_impedance_slave(_factory(cls, mode), push_at_hand)
    assert str(err.value).startswith(cls.__name__)
