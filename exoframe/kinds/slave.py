"""Slave robot: the arm the operator drives (pybullet, a real Franka, a lab's own)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from exoframe.kinds.base import Plugin, check_tick_period


class SlaveState:
    """Preallocated per-tick reading of the slave robot (filled in place by :meth:`SlaveRobot.read`).

    Attributes:
        q_rad: joint positions (n,), rad (or m for prismatic joints).
        dq_rad_s: joint velocities (n,), rad/s.
        ee_pos_m: end-effector position in the robot base frame (3,), m.
        ee_quat_xyzw: end-effector orientation in the base frame (4,), quaternion x, y, z, w.
        wrench_n: external wrench at the end-effector in the base frame (6,), [F (N), M (N m)];
            NaN where the robot cannot estimate it.
        fault_code: robot fault code, 0 when healthy.
    """

    __slots__ = ("q_rad", "dq_rad_s", "ee_pos_m", "ee_quat_xyzw", "wrench_n", "fault_code")

    def __init__(self, n: int) -> None:
        self.q_rad = np.zeros(n)
        self.dq_rad_s = np.zeros(n)
        self.ee_pos_m = np.zeros(3)
        self.ee_quat_xyzw = np.array([0.0, 0.0, 0.0, 1.0])
        self.wrench_n = np.full(6, np.nan)
        self.fault_code = 0


@dataclass
class SlaveContext:
    """What a slave robot is given at construction: tick period (s), clock, scene (from the profile)."""

    dt_s: float
    clock: object = None
    scene: object = None
    extras: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_tick_period(self)


class SlaveRobot(Plugin, ABC):
    """A slave robot.

    Subclasses set, before or in ``__init__``: ``joint_names`` (list of n), ``q_min_rad``/``q_max_rad``
    (n,), ``dq_max_rad_s`` (n,), ``urdf_path`` (a URDF whose chain from ``base_frame`` to ``ee_frame`` has
    exactly these movable joints, so a mapping can build a pinocchio model), ``ee_frame`` and ``base_frame``;
    optionally ``ddq_max_rad_s2`` and ``dddq_max_rad_s3``, the robot's own acceleration and jerk limits.
    """

    joint_names: list[str]
    q_min_rad: np.ndarray
    q_max_rad: np.ndarray
    dq_max_rad_s: np.ndarray
    urdf_path: str
    ee_frame: str
    base_frame: str = ""
    #: the robot's joint acceleration (rad/s^2) and jerk (rad/s^3) limits (n,); None: the safety layer's
    #: conservative defaults (10 rad/s^2, 5000 rad/s^3) apply
    ddq_max_rad_s2: np.ndarray | None = None
    dddq_max_rad_s3: np.ndarray | None = None

    def __init__(self, config, context: SlaveContext) -> None:
        self.config = config
        self.context = context

    @property
    def n_dof(self) -> int:
        """Number of controlled joints."""
        return len(self.joint_names)

    @abstractmethod
    def start(self) -> None:
        """Connect / create the robot; afterwards :meth:`read` gives its initial state."""

    @abstractmethod
    def command(self, q_rad: np.ndarray, dq_rad_s: np.ndarray) -> None:
        """Set the joint target for this tick (already shaped by the slave-side safety layer)."""

    @abstractmethod
    def step(self) -> None:
        """Advance the robot by one tick (physics step in simulation; no-op or sync on hardware)."""

    @abstractmethod
    def read(self, state: SlaveState) -> None:
        """Fill ``state`` with the robot's current state."""

    @abstractmethod
    def hold(self) -> None:
        """Hold the current position (safe state). Must not raise."""

    def close(self) -> None:
        """Release the robot (disconnect)."""
