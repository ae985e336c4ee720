"""Optional capabilities a plugin may have, checked once at start-up with ``isinstance``.

No device is special-cased by name: the session asks ``isinstance(slave, ReportsWrench)`` and so on.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable


@runtime_checkable
class ReportsWrench(Protocol):
    """A slave that fills ``SlaveState.wrench_n`` with a real external-wrench estimate."""

    reports_wrench: bool


@runtime_checkable
class ReportsClearance(Protocol):
    """A simulated slave that knows its scene: ``clearance_m()`` is the least signed distance between the arm
    and the scene's obstacles, m (negative: the depth the arm penetrates one; ``inf``: none within reach of the
    engine's query). The slave station reads it at the latch (``start_in_contact``)."""

    reports_clearance: bool

    def clearance_m(self) -> float:
        """The arm's least signed distance to the scene's obstacles, m."""


@runtime_checkable
class ReportsContactNormal(Protocol):
    """A simulated slave whose engine resolves each contact into a normal and a friction part:
    ``contact_normal_into(out)`` writes the unit direction of the contacts' summed *normal* force on the arm
    (slave base frame, pointing out of the surface) into ``out`` (3,) and returns True, or returns False (``out``
    untouched) when the last step had no contact. Friction is left out, so on a flat surface this is the surface
    normal whatever the slide (a measured force is tilted by friction). The slave station reads it on contact
    ticks for ``[safety.slave] contact_rate_removal = "normal"``; a real robot states its work surface's normal
    in ``[safety.slave] surface_normal`` instead."""

    reports_contact_normal: bool

    def contact_normal_into(self, out) -> bool:
        """The contacts' normal direction into ``out`` (3,); False when not in contact."""


def normal_direction_into(force_sum, out) -> bool:
    """For a :class:`ReportsContactNormal` slave: the unit direction of its summed normal contact force
    ``force_sum`` (3,) into ``out`` (3,) and True; False, ``out`` untouched, when the sum is zero (no contact)."""
    x, y, z = force_sum[0], force_sum[1], force_sum[2]
    s = math.sqrt(x * x + y * y + z * z)
    if not s > 0.0:
        return False
    out[0], out[1], out[2] = x / s, y / s, z / s
    return True


@runtime_checkable
class ArmLengthSensing(Protocol):
    """A master that fills ``MasterState.arm_lengths_m`` each tick (e.g. from the sliding rheostats)."""

    senses_arm_length: bool


@runtime_checkable
class HardwareEstop(Protocol):
    """A master with a hardware e-stop input reflected in ``MasterState.estop``."""

    has_hardware_estop: bool


@runtime_checkable
class TorqueSensing(Protocol):
    """A master that fills ``MasterState.tau_measured_nm`` (motor current or torque sensors)."""

    senses_torque: bool


def has_capability(obj, proto) -> bool:
    """True when ``obj`` implements the capability Protocol ``proto`` and its flag is set (checked at build)."""
    if not isinstance(obj, proto):
        return False
    attr = next(iter(a for a in proto.__annotations__))
    return bool(getattr(obj, attr, False))
