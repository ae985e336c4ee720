"""The slave-side contact reflex: a force/torque threshold on the measured end-effector wrench.

Like libfranka's collision behaviour, but in the safety layer, so every slave plugin that reports a wrench
has it: each slave tick the station calls :meth:`ContactReflex.check` on the robot's ``wrench_n`` (the wrench
acting on the robot, base frame). Above ``force_max_n`` (|F|) or ``torque_max_nm`` (|M|) it returns True and
the station records a ``contact_reflex`` fault: the slave holds at its measured pose (it stops pushing: a
torque-controlled slave's impedance target becomes the pose it is at) and the fault flag in its report puts
the master in its safe torque. A NaN wrench (not estimated) never trips it: the reflex needs a measurement.
Thresholds and their sources: :class:`exoframe.safety.config.ContactReflexSafety`, docs/safety.md.
"""

from __future__ import annotations

from exoframe.safety.config import ContactReflexSafety


class ContactReflex:
    """The per-tick threshold check (no allocation: Python floats only).

    Args:
        config: the profile's ``[safety.contact_reflex]`` table.

    Attributes:
        force_n, torque_nm: the last tick's |F| (N) and |M| (N m); peak_force_n: the largest |F| seen.
    """

    def __init__(self, config: ContactReflexSafety | None = None) -> None:
        self.config = config if config is not None else ContactReflexSafety()
        self._f2 = self.config.force_max_n ** 2
        self._m2 = self.config.torque_max_nm ** 2
        self._f2_now = self._m2_now = self._f2_peak = 0.0  # squared magnitudes: no square root per tick

    @property
    def force_n(self) -> float:
        """|F| of the last check, N."""
        return self._f2_now ** 0.5

    @property
    def torque_nm(self) -> float:
        """|M| of the last check, N m."""
        return self._m2_now ** 0.5

    @property
    def peak_force_n(self) -> float:
        """The largest |F| checked, N."""
        return self._f2_peak ** 0.5

    def check(self, wrench_n) -> bool:
        """True if the wrench (6,) [N, N m] is above either threshold (NaN entries compare False)."""
        fx, fy, fz, mx, my, mz = wrench_n.tolist()
        f2 = fx * fx + fy * fy + fz * fz
        m2 = mx * mx + my * my + mz * mz
        self._f2_now, self._m2_now = f2, m2
        if f2 > self._f2_peak:
            self._f2_peak = f2
        return f2 > self._f2 or m2 > self._m2

    def message(self) -> str:
        """What tripped, with the values (for the fault record)."""
        c = self.config
        return (f"contact wrench |F| = {self.force_n:.1f} N (limit {c.force_max_n:g} N), |M| = {self.torque_nm:.1f} "
                f"N m (limit {c.torque_max_nm:g} N m); slave holds at its measured pose, master safe torque")
