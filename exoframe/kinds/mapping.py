"""Master–slave mapping: from the master's end-effector pose (or joints) to slave joint targets."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from exoframe.kinds._arrays import array_field, owned_array
from exoframe.kinds.base import Plugin, check_tick_period

_IDENTITY_XYZW = np.array([0.0, 0.0, 0.0, 1.0])


class MappingResult:
    """Output of :meth:`Mapping.map`, filled in place.

    The arrays are the framework's, made at construction (or handed in as float64 buffers of the field's
    shape, used as is): read-only properties a mapping writes into (``out.q_rad[:] = ...``) and cannot
    rebind (assigning raises :class:`AttributeError`). The scalars are plain attributes.

    Attributes:
        q_rad: slave joint target (n,), rad.
        dq_rad_s: slave joint velocity target (n,), rad/s (finite difference of targets when not known).
        target_pos_m: the slave end-effector target position in the slave base frame (3,), m.
        target_quat_xyzw: the target orientation (4,).
        reached: True when the IK met its tolerance this tick.
        residual_m: remaining position error of the solution, m.
        residual_rad: remaining orientation error of the solution, rad.
        solve_us: time the solve took, µs (filled by the mapping; 0 when not measured).
    """

    __slots__ = ("_q_rad", "_dq_rad_s", "_target_pos_m", "_target_quat_xyzw", "reached", "residual_m",
                 "residual_rad", "solve_us")

    q_rad = array_field("q_rad", "Slave joint target (n,), rad.", "out")
    dq_rad_s = array_field("dq_rad_s", "Slave joint velocity target (n,), rad/s.", "out")
    target_pos_m = array_field("target_pos_m", "End-effector target position, slave base frame (3,), m.", "out")
    target_quat_xyzw = array_field("target_quat_xyzw", "End-effector target orientation (4,), x, y, z, w.", "out")

    def __init__(self, n: int, *, q_rad: np.ndarray | None = None, dq_rad_s: np.ndarray | None = None,
                 target_pos_m: np.ndarray | None = None, target_quat_xyzw: np.ndarray | None = None) -> None:
        self._q_rad = owned_array("MappingResult", "q_rad", q_rad, (n,), 0.0)
        self._dq_rad_s = owned_array("MappingResult", "dq_rad_s", dq_rad_s, (n,), 0.0)
        self._target_pos_m = owned_array("MappingResult", "target_pos_m", target_pos_m, (3,), 0.0)
        self._target_quat_xyzw = owned_array("MappingResult", "target_quat_xyzw", target_quat_xyzw, (4,),
                                             _IDENTITY_XYZW)
        self.reached = True
        self.residual_m = 0.0
        self.residual_rad = 0.0
        self.solve_us = 0.0


@dataclass
class MappingContext:
    """What a mapping is given: the slave's kinematic description and the operator's teleop parameters.

    Attributes:
        slave: the started :class:`~exoframe.kinds.slave.SlaveRobot` (read only its description:
            ``urdf_path``, ``ee_frame``, ``joint_names``, limits).
        scale: position scale factor s of eq. (5), dimensionless.
        dt_s: tick period, s.
        profile: the operator's profile.
    """

    slave: object
    scale: float
    dt_s: float
    profile: object = None
    extras: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_tick_period(self)


def master_to_slave_rpy(config, context: "MappingContext") -> list[float]:
    """The base rotation a mapping uses: its config's ``master_to_slave_rpy_rad`` if set, else the profile's
    ``teleop.master_to_slave_rpy_rad`` (one source of truth for motion and for the reflected force)."""
    rpy = getattr(config, "master_to_slave_rpy_rad", None)
    if rpy is None and context.profile is not None:
        rpy = context.profile.teleop.master_to_slave_rpy_rad
    return list(rpy) if rpy is not None else [0.0, 0.0, 0.0]


class Mapping(Plugin, ABC):
    """A master–slave mapping. ``map`` runs every tick on preallocated arrays.

    ``R_ms`` (3, 3) is the rotation of the master base frame into the slave base frame this mapping applies;
    the slave station uses it to express the reported contact wrench in the master's frame (identity for
    mappings that do not rotate, e.g. joint space).
    """

    R_ms: np.ndarray = np.eye(3)

    def __init__(self, config, context: MappingContext) -> None:
        self.config = config
        self.context = context

    @abstractmethod
    def reset(self, sample, slave_state) -> None:
        """Latch the reference: the current master sample and slave state correspond from now on.

        Called when teleoperation engages and at every re-clutch, so the slave target is continuous.
        """

    @abstractmethod
    def map(self, sample, slave_state, out: MappingResult) -> None:
        """Fill ``out`` with the slave target for master ``sample`` (a :class:`~exoframe.messages.MasterSample`)."""
