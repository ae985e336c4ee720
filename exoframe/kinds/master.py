"""Master device: the exoskeleton (real, simulated or replayed) the operator wears."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from exoframe.kinds.base import Plugin, check_tick_period

N_MASTER_JOINTS = 7


class MasterState:
    """Preallocated per-tick reading of the master device (filled in place by :meth:`MasterDevice.read`).

    Attributes:
        q_rad: actuated joint angles (7,), rad.
        dq_rad_s: joint velocities (7,), rad/s.
        tau_measured_nm: measured joint torques (7,), N m (NaN where the device has no torque sensing).
        passive: passive scapular-module joint values (6,), m or rad (zero where not sensed).
        arm_lengths_m: measured [upper arm, forearm] lengths (2,), m (NaN where not sensed).
        estop: True while a hardware e-stop is pressed.
        fault_code: device fault code, 0 when healthy.
    """

    __slots__ = ("q_rad", "dq_rad_s", "tau_measured_nm", "passive", "arm_lengths_m", "estop", "fault_code")

    def __init__(self, n: int = N_MASTER_JOINTS) -> None:
        self.q_rad = np.zeros(n)
        self.dq_rad_s = np.zeros(n)
        self.tau_measured_nm = np.full(n, np.nan)
        self.passive = np.zeros(6)
        self.arm_lengths_m = np.full(2, np.nan)
        self.estop = False
        self.fault_code = 0


@dataclass
class MasterContext:
    """What a master device is given at construction.

    Attributes:
        profile: the operator's :class:`exoframe.profile.Profile`.
        dt_s: tick period, s.
        exo: the operator's exoskeleton model (:class:`exoframe.exo.model.ExoModel`), already sized to the
            profile's arm lengths; a simulated device may integrate its dynamics, a real one may ignore it.
        clock: the session's clock (so a device never reads wall time itself).
        extras: free-form per-run options (e.g. the run's output directory).
    """

    profile: object
    dt_s: float
    exo: object
    clock: object = None
    extras: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_tick_period(self)


class MasterDevice(Plugin, ABC):
    """A master device. Per-tick calls fill/consume preallocated arrays and never allocate.

    A simulated device accumulates the time it spends simulating the world (operator, arm dynamics) in
    ``sim_ns``, so benchmarks can exclude it the way they exclude the slave's physics step.
    """

    sim_ns: int = 0

    def __init__(self, config, context: MasterContext) -> None:
        self.config = config
        self.context = context

    @abstractmethod
    def start(self) -> None:
        """Bring the device up (find motors, enable, ramp in). Raise with a clear message on failure."""

    @abstractmethod
    def read(self, t_s: float, state: MasterState) -> None:
        """Fill ``state`` with the device's reading at time ``t_s`` (s)."""

    @abstractmethod
    def write(self, tau_nm: np.ndarray) -> None:
        """Apply joint torques ``tau_nm`` (7,), N m. Already inside the safety envelope."""

    @abstractmethod
    def safe_stop(self) -> None:
        """Enter the safe state: zero torque plus damping only. Must not raise."""

    def close(self) -> None:
        """Release the device; must leave every motor disabled. Called on every exit path."""
        self.safe_stop()
