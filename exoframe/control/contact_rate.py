"""Contact-rate removal (opt-in): in contact, the slave's command carries no end-effector linear rate.

Why: a torque-controlled slave's impedance damps against the target's rate, ``D J (dq_target - dq)``
(:mod:`exoframe.slave_control.impedance`), so that a moving target is followed without the lag ``D v / K``.
In contact the target's rate is also a force source, ``D J_v dq_target``, that no observer sees. The master's
hand signal carries the encoders' jitter (docs/control.md, "The command filter"), whose rate reaches tens of
mm/s from tick to tick; through ``D`` that is broadband force noise of a few newtons, and on a springy surface
(a lightly damped contact mode near 25 Hz) it rings the press until contact breaks. With the linear rate taken
out, the damper acts on the measured velocity alone, ``-D v`` (Franka's ``cartesian_impedance_example``
exactly): it only dissipates. The orientation keeps its rate, and the target's position, so the press and the
slide, is untouched; a slide then lags its target by ``D v / K`` (3.2 mm at 45 mm/s with the experiment's
K = 800 N/m, D = 56.6 N s/m).

"In contact" is the passivity slave port's test (``|F| >= free_force_n`` this tick). It is motion shaping, like
the safety filter before it, so it acts with the passivity layer's controllers on or off (``[safety.slave]
contact_rate_removal``, default off: docs/control.md gives the grid it was measured on). It needs the safety
filter's kinematics as a compiled chain, and costs one compiled call per tick in contact.
"""

from __future__ import annotations

import numpy as np

from exoframe.kinematics.chain import kinematics_work


class ContactRate:
    """Removes the slave command's end-effector linear rate (in contact: the caller decides when).

    Args:
        kinematics: the safety filter's :class:`~exoframe.safety.slave_kinematics.EEKinematics` (its compiled
            chain and base rotation), or None (then it is inactive).
        n_joints: the slave's joint count.
        enabled: ``[safety.slave] contact_rate_removal``.

    Attributes:
        active: it can act (enabled, and a compiled chain is there).
        removed_m_s: the linear speed taken out on the last call, m/s.
        ticks: calls so far.
    """

    def __init__(self, kinematics, n_joints: int, enabled: bool = False) -> None:
        chain = getattr(kinematics, "_chain", None)
        self.active = bool(enabled) and chain is not None
        n = int(n_joints)
        self._chain = chain
        self._r_bt = getattr(kinematics, "_R_bt", np.eye(3))
        self._p_b = getattr(kinematics, "_p_b", np.zeros(3))
        self._kin = kinematics_work(n)
        self._j6, self._a6 = np.zeros((6, n)), np.zeros((6, 6))
        self._b6, self._y6 = np.zeros(6), np.zeros(6)
        self._remove = None
        if self.active:  # the compiled pass loads only when it can act (~17 ms of every station's start-up)
            from exoframe._kernels.contact_rate import remove_linear_rate

            self._remove = remove_linear_rate
        self.removed_m_s = 0.0
        self.ticks = 0

    def apply(self, q_rad: np.ndarray, dq_cmd_rad_s: np.ndarray) -> float:
        """Take the end-effector's linear rate out of ``dq_cmd_rad_s`` (n,) in place, keeping its angular rate,
        with the Jacobian at the measured joints ``q_rad`` (n,). Returns the linear speed removed, m/s.
        Only on an :attr:`active` guard."""
        c = self._remove(self._chain, q_rad, self._r_bt, self._p_b, self._kin, dq_cmd_rad_s, self._j6, self._a6,
                         self._b6, self._y6)
        self.removed_m_s = c
        self.ticks += 1
        return c
