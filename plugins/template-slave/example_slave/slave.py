"""TEMPLATE: an ideal kinematic arm. Replace the body of each method with calls to your robot's SDK.

What exoframe needs from a slave (see exoframe/kinds/slave.py):
- a pydantic ``Config`` (frozen, unknown fields rejected: subclass ``PluginConfig``), units in descriptions;
- ``joint_names``, ``q_min_rad``, ``q_max_rad``, ``dq_max_rad_s`` and a URDF (``urdf_path``, ``ee_frame``,
  ``base_frame``) whose chain has exactly these joints, so mappings can build an IK model;
- ``start`` / ``command`` / ``step`` / ``read`` / ``hold`` / ``close``. Per-tick methods must not allocate
  much: write into the preallocated arrays you are given.
Run ``exoframe.testing.check_slave`` on it from your tests (see tests/test_example_slave.py).
"""

from __future__ import annotations

import os

import numpy as np
import pinocchio as pin
from pydantic import Field

from exoframe.kinds.base import PluginConfig
from exoframe.kinds.slave import SlaveContext, SlaveRobot, SlaveState

HERE = os.path.dirname(__file__)


class ExampleSlaveConfig(PluginConfig):
    """Settings of the example arm (a real plugin: address, gains, limits ...)."""

    q_start_rad: list[float] = Field(default=[0.0, 0.3, 1.2], min_length=3, max_length=3,
                                     description="start posture, rad")
    velocity_scale: float = Field(default=1.0, gt=0.0, le=1.0,
                                  description="fraction of the URDF velocity limits the arm may use")


class ExampleSlave(SlaveRobot):
    """An ideal arm: each step moves the joints toward the command at most dq_max * dt."""

    Config = ExampleSlaveConfig
    # set True (and fill SlaveState.wrench_n) if your robot estimates the end-effector wrench
    reports_wrench = False

    def __init__(self, config: ExampleSlaveConfig, context: SlaveContext) -> None:
        super().__init__(config, context)
        self.urdf_path = os.path.join(HERE, "example_arm.urdf")
        self.ee_frame = "tool"
        self.base_frame = "base"
        self.joint_names = ["yaw", "shoulder", "elbow"]
        self.q_min_rad = np.array([-2.5, -1.5, 0.1])
        self.q_max_rad = np.array([2.5, 1.5, 2.5])
        self.dq_max_rad_s = np.array([1.5, 1.5, 2.0]) * config.velocity_scale
        self._q = np.zeros(3)
        self._dq = np.zeros(3)
        self._target = np.zeros(3)
        self._step = np.zeros(3)
        self._fk = None

    def start(self) -> None:
        """Build the kinematics and start at the configured posture (clipped to the limits)."""
        # a real robot: connect here (with a timeout and a clear error when unreachable)
        from exoframe.kinematics.arm_model import ArmModel

        self._fk = ArmModel.from_slave(self)
        self._q[:] = np.clip(self.config.q_start_rad, self.q_min_rad, self.q_max_rad)
        self._target[:] = self._q

    def command(self, q_rad: np.ndarray, dq_rad_s: np.ndarray) -> None:
        """Set the joint target from ``q_rad`` (rad), clipped to the joint limits; ``dq_rad_s`` is unused."""
        np.clip(q_rad, self.q_min_rad, self.q_max_rad, out=self._target)

    def step(self) -> None:
        """Move toward the target by at most ``dq_max_rad_s`` times the tick period."""
        # a real robot: nothing (its controller runs) or wait for the next state
        dt = self.context.dt_s
        np.subtract(self._target, self._q, out=self._step)
        np.clip(self._step, -self.dq_max_rad_s * dt, self.dq_max_rad_s * dt, out=self._step)
        self._q += self._step
        np.multiply(self._step, 1.0 / dt, out=self._dq)

    def read(self, state: SlaveState) -> None:
        """Fill ``state`` with the joint state and the end-effector pose in the base frame."""
        state.q_rad[:] = self._q
        state.dq_rad_s[:] = self._dq
        p, R = self._fk.fk(self._q)  # a real robot: its own end-effector pose, in the base frame
        state.ee_pos_m[:] = p
        state.ee_quat_xyzw[:] = pin.Quaternion(R).coeffs()
        state.fault_code = 0

    def hold(self) -> None:
        """Hold the current position: the target becomes the present posture."""
        self._target[:] = self._q

    def close(self) -> None:
        """Nothing to release in the example."""
        pass  # a real robot: disconnect, leave the brakes engaged
