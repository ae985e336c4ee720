"""Master device: the exoskeleton (real, simulated or replayed) the operator wears."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from exoframe.kinds._arrays import array_field, owned_array
from exoframe.kinds.base import Plugin, check_tick_period

N_MASTER_JOINTS = 7


class MasterState:
    """Per-tick reading of the master device, filled in place by :meth:`MasterDevice.read`.

    The arrays are the framework's, made (or handed in) at construction: read-only properties a device
    writes into (``state.q_rad[:] = ...``, ``np.copyto(state.q_rad, ...)``) and cannot rebind (assigning
    raises :class:`AttributeError`). Any array may be passed in as a buffer another record owns (a float64
    array of the field's shape, used as is): the master station builds its state over the outgoing
    :class:`~exoframe.messages.MasterSample`'s ``q_rad``, ``dq_rad_s`` and ``arm_lengths_m``, so the device
    reads straight into the sample. The scalars are plain attributes.

    Attributes:
        q_rad: actuated joint angles (7,), rad.
        dq_rad_s: joint velocities (7,), rad/s.
        tau_measured_nm: measured joint torques (7,), N m (NaN where the device has no torque sensing).
        passive: passive scapular-module joint values (6,), m or rad (zero where not sensed).
        arm_lengths_m: measured [upper arm, forearm] lengths (2,), m (NaN where not sensed).
        estop: True while a hardware e-stop is pressed.
        fault_code: device fault code, 0 when healthy.
    """

    __slots__ = ("_q_rad", "_dq_rad_s", "_tau_measured_nm", "_passive", "_arm_lengths_m", "estop", "fault_code")

    q_rad = array_field("q_rad", "Actuated joint angles (7,), rad.")
    dq_rad_s = array_field("dq_rad_s", "Joint velocities (7,), rad/s.")
    tau_measured_nm = array_field("tau_measured_nm", "Measured joint torques (7,), N m (NaN: not sensed).")
    passive = array_field("passive", "Passive scapular-module joint values (6,), m or rad (zero: not sensed).")
    arm_lengths_m = array_field("arm_lengths_m", "Measured [upper arm, forearm] lengths (2,), m (NaN: not sensed).")

    def __init__(self, n: int = N_MASTER_JOINTS, *, q_rad: np.ndarray | None = None,
                 dq_rad_s: np.ndarray | None = None, tau_measured_nm: np.ndarray | None = None,
                 passive: np.ndarray | None = None, arm_lengths_m: np.ndarray | None = None) -> None:
        self._q_rad = owned_array("MasterState", "q_rad", q_rad, (n,), 0.0)
        self._dq_rad_s = owned_array("MasterState", "dq_rad_s", dq_rad_s, (n,), 0.0)
        self._tau_measured_nm = owned_array("MasterState", "tau_measured_nm", tau_measured_nm, (n,), np.nan)
        self._passive = owned_array("MasterState", "passive", passive, (6,), 0.0)
        self._arm_lengths_m = owned_array("MasterState", "arm_lengths_m", arm_lengths_m, (2,), np.nan)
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
    ``sim_ns``, so benchmarks can exclude it the way they exclude the slave's physics step. It measures with the
    session clock's ``compute_ns`` (``context.clock``: wall time, or the thread's CPU time on the sim clock),
    so the world's time subtracts from the tick's like for like.

    A device whose input runs out (a replayed recording) sets ``finished`` to True in the :meth:`read` that
    returned its last reading: the run ends normally after that tick (a live device never sets it).
    """

    sim_ns: int = 0
    finished: bool = False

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
