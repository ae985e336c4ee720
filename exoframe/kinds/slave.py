"""Slave robot: the arm the operator drives (pybullet, a real Franka, a lab's own)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from exoframe.kinds._arrays import array_field, owned_array
from exoframe.kinds.base import Plugin, check_tick_period

_IDENTITY_XYZW = np.array([0.0, 0.0, 0.0, 1.0])


class SlaveState:
    """Per-tick reading of the slave robot, filled in place by :meth:`SlaveRobot.read`.

    The arrays are the framework's, made at construction (or handed in as float64 buffers of the field's
    shape, used as is): read-only properties a robot writes into (``state.q_rad[:] = ...``) and cannot
    rebind (assigning raises :class:`AttributeError`). ``fault_code`` is a plain attribute.

    Attributes:
        q_rad: joint positions (n,), rad (or m for prismatic joints).
        dq_rad_s: joint velocities (n,), rad/s.
        ee_pos_m: end-effector position in the robot base frame (3,), m.
        ee_quat_xyzw: end-effector orientation in the base frame (4,), quaternion x, y, z, w.
        wrench_n: external wrench at the end-effector in the base frame (6,), [F (N), M (N m)];
            NaN where the robot cannot estimate it.
        fault_code: robot fault code, 0 when healthy.
    """

    __slots__ = ("_q_rad", "_dq_rad_s", "_ee_pos_m", "_ee_quat_xyzw", "_wrench_n", "fault_code")

    q_rad = array_field("q_rad", "Joint positions (n,), rad (m for prismatic joints).")
    dq_rad_s = array_field("dq_rad_s", "Joint velocities (n,), rad/s.")
    ee_pos_m = array_field("ee_pos_m", "End-effector position in the robot base frame (3,), m.")
    ee_quat_xyzw = array_field("ee_quat_xyzw", "End-effector orientation in the base frame (4,), x, y, z, w.")
    wrench_n = array_field("wrench_n", "External end-effector wrench in the base frame (6,), [N, N m]; NaN: "
                                       "not estimated.")

    def __init__(self, n: int, *, q_rad: np.ndarray | None = None, dq_rad_s: np.ndarray | None = None,
                 ee_pos_m: np.ndarray | None = None, ee_quat_xyzw: np.ndarray | None = None,
                 wrench_n: np.ndarray | None = None) -> None:
        self._q_rad = owned_array("SlaveState", "q_rad", q_rad, (n,), 0.0)
        self._dq_rad_s = owned_array("SlaveState", "dq_rad_s", dq_rad_s, (n,), 0.0)
        self._ee_pos_m = owned_array("SlaveState", "ee_pos_m", ee_pos_m, (3,), 0.0)
        self._ee_quat_xyzw = owned_array("SlaveState", "ee_quat_xyzw", ee_quat_xyzw, (4,), _IDENTITY_XYZW)
        self._wrench_n = owned_array("SlaveState", "wrench_n", wrench_n, (6,), np.nan)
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
