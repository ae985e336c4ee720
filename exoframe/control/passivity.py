"""The time-domain passivity layer on the force path (Hannaford and Ryu 2002; Ryu, Artigas and Preusche's
two-port for delayed teleoperation): one observer + controller per port, energy exchanged across the link.

The stations build it (``exoframe.runtime.master`` / ``exoframe.runtime.slave``) from the profile's
``[safety.passivity]`` table, so, like the envelope, no feedback strategy can skip it. Equations and sign
conventions: ``docs/control.md``, "Time-domain passivity". The per-tick passes are compiled
(``exoframe._kernels.passivity``) and work on state arrays preallocated here.

* **Master port** (impedance type: velocity in, force out): power into the operator
  ``P_M = (tau_h - G) . dq_h`` (W). ``E_out,M = sum max(P_M, 0) dt``, ``E_in,M = sum max(-P_M, 0) dt``. Observer
  ``W_M(k) = E_in,S(k - d) - E_out,M(k)`` with the slave's ``E_in,S`` as last received. Controller: scales the
  feedback torque ``tau_h - G`` by ``sigma`` in [0, 1] so that ``W_M`` never drops below 0.
* **Slave port** (admittance type: force in, velocity out): ``P_S = lambda_f F . v_ref`` (W, master frame,
  F the force on the slave, v_ref the rate of the position reference the mapping takes), positive into the
  channel. ``E_in,S``, ``E_out,S`` alike; ``W_S(k) = E_in,M(k - d) - E_out,S(k)``. Controller: adds ``beta F``
  to the reference's rate (the reference yields along the force) so that ``W_S`` never drops below 0; the
  offset it leaves relaxes in free space, where the port carries no power.
"""

from __future__ import annotations

import numpy as np

from exoframe._kernels import passivity as K
from exoframe._kernels.common import entry


class MasterPassivity:
    """The master port's observer and controller; :meth:`apply` once per tick, after eq. (16), before the
    envelope.

    Attributes:
        state: float64 (``K.M_SIZE``,): see ``exoframe._kernels.passivity`` ``M_*``.
        enabled: False: observe only (the controller never scales; the observer still logs).
    """

    def __init__(self, dt_s: float, enabled: bool = True) -> None:
        self.dt = float(dt_s)
        self.enabled = bool(enabled)
        self.state = np.zeros(K.M_SIZE)
        self.state[K.M_SIGMA] = 1.0
        self._step = entry(K.master_port)

    def apply(self, tau_nm: np.ndarray, gravity_nm: np.ndarray, dq_rad_s: np.ndarray, e_in_remote_j: float) -> None:
        """One tick: observe the port and (enabled) scale the feedback part of ``tau_nm`` in place (N m)."""
        self._step(tau_nm, gravity_nm, dq_rad_s, e_in_remote_j, self.dt, self.enabled, self.state)

    @property
    def energy_in_j(self) -> float:
        """E_in,M: energy the operator put into the channel, J."""
        return float(self.state[K.M_E_IN])

    @property
    def energy_out_j(self) -> float:
        """E_out,M: energy the feedback delivered to the operator, J."""
        return float(self.state[K.M_E_OUT])

    @property
    def observed_j(self) -> float:
        """W_M after the controller, J."""
        return float(self.state[K.M_W])


class SlavePassivity:
    """The slave port's observer and controller; :meth:`apply` once per tick, on the received reference,
    before the mapping.

    Args:
        dt_s: tick period, s.
        enabled: False: observe only (the reference passes unchanged).
        free_force_n: below this |F| the port counts as free and the controller's offset relaxes, N.
        relax_s: the offset's relaxation time constant in free space, s.
        bounce_damping_s: the bounce governor's gain tau_d, s: in the flight after a contact (for
            ``bounce_window_s``), the reference is offset by ``-tau_d min(v_n + v_out, 0) n`` (v_n the slave's
            measured speed along the contact normal n, master units; v_out its rebound speed as the contact
            ended): a normal damping K tau_d, for a slave of stiffness K, on the approach speed beyond the rebound
            (0: off; docs/control.md).
        bounce_window_s: how long after a contact ends the governor stays on, s.
    """

    def __init__(self, dt_s: float, enabled: bool = True, free_force_n: float = 0.5, relax_s: float = 0.2,
                 bounce_damping_s: float = 0.1, bounce_window_s: float = 0.3) -> None:
        self.dt = float(dt_s)
        self.enabled = bool(enabled)
        self.free_force_n, self.relax_s = float(free_force_n), float(relax_s)
        self.bounce_damping_s, self.bounce_window_s = float(bounce_damping_s), float(bounce_window_s)
        self.state = np.zeros(K.S_SIZE)
        self.state[K.S_TFLY] = -1.0
        self.r_ms = np.eye(3)
        self.ee_s = np.zeros(3)
        self.scale = 1.0
        self._step = entry(K.slave_port)
        self.raw_m = np.zeros(3)  # the reference as received (the sample's own array is rewritten)

    def attach_slave(self, ee_pos_m: np.ndarray, r_ms: np.ndarray, scale: float) -> None:
        """The bounce governor's inputs: the slave's measured end-effector position (3,), slave base frame, read in
        place every tick; the mapping's rotation R_ms (3, 3) and scale s (slave motion = s R_ms master motion)."""
        if not scale > 0.0:
            raise ValueError(f"SlavePassivity: mapping scale {scale!r}; allowed: > 0")
        self.ee_s, self.r_ms, self.scale = ee_pos_m, np.ascontiguousarray(r_ms, dtype=float), float(scale)

    def reset(self) -> None:
        """A new latch: the reference restarts (no rate across the jump), the offset is dropped and the bounce
        governor forgets the last contact."""
        self.state[K.S_OFF:K.S_SIZE] = 0.0
        self.state[K.S_TFLY] = -1.0

    def apply(self, p_ref_m: np.ndarray, fresh: bool, force_n: np.ndarray, lambda_f: float,
              e_in_remote_j: float) -> None:
        """One tick: ``p_ref_m`` (3,) the reference (rewritten in place when enabled; ``fresh``: it is a newly
        received one, else it still holds last tick's output), ``force_n`` the force on the slave in the same
        frame (N; its first three entries are read), ``lambda_f`` the master's power scale."""
        self._step(self.raw_m, p_ref_m, fresh, force_n, lambda_f, e_in_remote_j, self.dt, self.free_force_n,
                   self.relax_s, self.r_ms, self.ee_s, self.scale, self.bounce_damping_s, self.bounce_window_s,
                   self.enabled, self.state)

    @property
    def energy_in_j(self) -> float:
        """E_in,S: energy the environment put into the channel, J."""
        return float(self.state[K.S_E_IN])

    @property
    def energy_out_j(self) -> float:
        """E_out,S: energy the channel delivered to the environment, J."""
        return float(self.state[K.S_E_OUT])

    @property
    def observed_j(self) -> float:
        """W_S after the controller, J."""
        return float(self.state[K.S_W])


def with_passivity(profile, enabled: bool):
    """A copy of ``profile`` (frozen) with ``[safety.passivity] enabled = enabled`` (``--passivity on|off``)."""
    saf = profile.safety
    pas = saf.passivity.model_copy(update={"enabled": bool(enabled)})
    return profile.model_copy(update={"safety": saf.model_copy(update={"passivity": pas})})
