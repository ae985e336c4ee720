"""Contact-rate removal: in contact, the slave's command carries no end-effector rate along the contact normal
(``"normal"``), or no linear rate at all (``"linear"``).

Why: a torque-controlled slave's impedance damps against the target's rate, ``D J (dq_target - dq)``
(:mod:`exoframe.slave_control.impedance`), so that a moving target is followed without the lag ``D v / K``.
In contact the target's rate is also a force source, ``D J_v dq_target``, that no observer sees. The master's
hand signal carries the encoders' jitter (docs/control.md, "The command filter"), whose rate reaches tens of
mm/s from tick to tick; through ``D`` that is broadband force noise of a few newtons, and on a springy surface
(a lightly damped contact mode near 25 Hz) it rings the press until contact breaks. With the linear rate taken
out, the damper acts on the measured velocity alone, ``-D v`` (Franka's ``cartesian_impedance_example``
exactly): it only dissipates. The orientation keeps its rate, and the target's position, so the press and the
slide, is untouched. ``"linear"`` also takes the slide's rate, which then lags its target by ``D v / K`` (3.2 mm
at 45 mm/s with the experiment's K = 800 N/m, D = 56.6 N s/m). ``"normal"`` takes only ``(n . v) n``: the
surface's normal ``n`` comes from the slave's engine (:class:`~exoframe.kinds.ReportsContactNormal`: the
contacts' normal force, friction left out) or from the profile's stated ``surface_normal``. The measured force
is no substitute: friction tilts it by ~27 deg in the experiment's slide, which turns part of the slide's rate
into a normal one.

"In contact" is the passivity slave port's test (``|F| >= free_force_n`` this tick). It is motion shaping, like
the safety filter before it, so it acts with the passivity layer's controllers on or off (``[safety.slave]
contact_rate_removal``: docs/control.md gives the grid it was measured on). It needs the safety filter's
kinematics as a compiled chain, and costs one compiled call per tick in contact.
"""

from __future__ import annotations

import numpy as np

from exoframe.exceptions import ConfigError
from exoframe.kinematics.chain import kinematics_work
from exoframe.safety.config import unit_normal

#: the modes of ``[safety.slave] contact_rate_removal``
MODES = ("auto", "normal", "linear", "off")


class ContactRate:
    """Removes the slave command's end-effector rate along the contact normal, or all its linear rate (in
    contact: the caller decides when).

    Args:
        kinematics: the safety filter's :class:`~exoframe.safety.slave_kinematics.EEKinematics` (its compiled
            chain and base rotation), or None (then it is inactive).
        n_joints: the slave's joint count.
        mode: ``[safety.slave] contact_rate_removal``, one of :data:`MODES` (True / False: ``"linear"`` /
            ``"off"``); ``"auto"`` is ``"normal"`` when a normal is known (a reporting slave or a stated one),
            else ``"off"``.
        normal_into: the slave's ``contact_normal_into`` (:class:`~exoframe.kinds.ReportsContactNormal`), or
            None.
        surface_normal: the profile's stated surface normal (3,), slave base frame, or None; used on a tick the
            slave reports no normal (or when it cannot).
        dq_max_rad_s: the joint speed caps (n,) the removal keeps the command within (the safety filter's), or
            None: unbounded. Near a singularity the least-norm change is scaled down to respect them.

    Raises:
        ConfigError: an unknown mode, or ``"normal"`` with neither a reporting slave nor a stated normal.

    Attributes:
        mode: the mode in force (``"auto"`` resolved).
        active: it can act (a mode other than ``"off"``, and a compiled chain is there).
        removed_m_s: the speed taken out on the last call, m/s.
        ticks: calls that took a rate out.
        unknown_normal_ticks: ``"normal"`` calls that found no normal (and removed nothing).
    """

    def __init__(self, kinematics, n_joints: int, mode="off", normal_into=None, surface_normal=None,
                 dq_max_rad_s=None) -> None:
        mode = {True: "linear", False: "off"}.get(mode, mode) if isinstance(mode, bool) else mode
        if mode not in MODES:
            raise ConfigError(f"contact_rate_removal must be one of {', '.join(map(repr, MODES))}; got {mode!r}")
        self._stated = None
        if surface_normal is not None:
            try:
                self._stated = np.array(unit_normal(np.ravel(surface_normal)))
            except ValueError as err:
                raise ConfigError(str(err)) from None
        if mode == "auto":
            mode = "normal" if normal_into is not None or self._stated is not None else "off"
        if mode == "normal" and normal_into is None and self._stated is None:
            raise ConfigError("contact_rate_removal = 'normal' needs the contact normal: this slave does not "
                              "report one (the ReportsContactNormal capability), so state the work surface's "
                              "outward normal in the slave base frame as [safety.slave] surface_normal (e.g. "
                              "[0, 0, 1] for a table), or use 'linear'")
        self.mode = mode
        chain = getattr(kinematics, "_chain", None)
        self.active = mode != "off" and chain is not None
        n = int(n_joints)
        self._chain = chain
        self._r_bt = getattr(kinematics, "_R_bt", np.eye(3))
        self._p_b = getattr(kinematics, "_p_b", np.zeros(3))
        self._kin = kinematics_work(n)
        self._j6, self._a6 = np.zeros((6, n)), np.zeros((6, 6))
        self._b6, self._y6 = np.zeros(6), np.zeros(6)
        self._cap = (np.full(n, np.inf) if dq_max_rad_s is None
                     else np.array(np.broadcast_to(np.asarray(dq_max_rad_s, dtype=np.float64), (n,))))  # a copy
        self.normal = np.zeros(3)  # the normal of the last call (zeros: all linear rate, or none known)
        self._normal_into = normal_into if mode == "normal" else None
        #: where the normal comes from: "slave" (its contacts, the stated one as fallback), "stated", or None
        self.normal_source = (None if mode != "normal" or chain is None
                              else "slave" if normal_into is not None else "stated")
        self._remove = None
        if self.active:  # the compiled pass loads only when it can act (~17 ms of every station's start-up)
            from exoframe._kernels.contact_rate import remove_linear_rate

            self._remove = remove_linear_rate
        self.removed_m_s = 0.0
        self.ticks = 0  # calls that took a rate out
        self.unknown_normal_ticks = 0

    def summary(self) -> dict:
        """The mode in force, the normal's source and the ticks it acted on (the run summary's
        ``contact_rate_removal``)."""
        return {"mode": self.mode if self.active else "off", "normal_source": self.normal_source,
                "ticks": self.ticks, "unknown_normal_ticks": self.unknown_normal_ticks}

    def apply(self, q_rad: np.ndarray, dq_cmd_rad_s: np.ndarray) -> float:
        """Take the end-effector's rate along the contact normal (``"normal"``) or its whole linear rate
        (``"linear"``) out of ``dq_cmd_rad_s`` (n,) in place, keeping its angular rate, with the Jacobian at the
        measured joints ``q_rad`` (n,). Returns the speed removed, m/s. Only on an :attr:`active` guard."""
        nrm = self.normal
        if self.mode == "normal":
            get = self._normal_into
            if get is None or not get(nrm):
                if self._stated is None:
                    self.unknown_normal_ticks += 1
                    self.removed_m_s = 0.0
                    return 0.0
                nrm[:] = self._stated
        c = self._remove(self._chain, q_rad, self._r_bt, self._p_b, self._kin, dq_cmd_rad_s, nrm, self._cap,
                         self._j6, self._a6, self._b6, self._y6)
        self.removed_m_s = c
        if c > 0.0:
            self.ticks += 1
        return c
