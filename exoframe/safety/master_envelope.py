"""Operator-side safety envelope: every torque the master writes passes :meth:`MasterEnvelope.apply`.

Requirements (paper, "Requirements of design"): joint torque <= 80 % of the operator's physiological
maximum, joint speed <= 120 deg/s, joint acceleration <= 3.6 rad/s^2.

How the motion limits act (the exoskeleton cannot stop the human, it can only stop helping and resist):

* Torque: each joint is clipped to ``tau_max_nm = min(0.8 * physiological_max, motor_peak)``. This clip is
  the last operation, so nothing (damping included) can leave the envelope.
* Speed: a weight ``w_v`` ramps linearly from 0 at ``soft_fraction * 120 deg/s`` to 1 at 120 deg/s. The part
  of the requested torque that does positive work along the motion (``tau_i * dq_i > 0``) is scaled by
  ``1 - w_v`` -- at and above the limit the controller adds no energy in the direction of motion -- and a
  viscous torque ``-w * kd_i * dq_i`` is added (``w = max(w_v, w_a)``). Damping is dissipative
  (``tau * dq <= 0``), so it can only slow the joint. The ramp avoids a torque step at the threshold.
* Acceleration: ``ddq`` is a first-order low-pass filtered finite difference of ``dq`` (cut-off
  ``accel_filter_hz``). A weight ``w_a`` ramps the same way up to 3.6 rad/s^2; the part of the torque that
  pushes along the acceleration (``tau_i * ddq_i > 0``) is scaled by ``1 - w_a`` and the same damping acts.
* Non-finite inputs: a NaN/Inf requested torque entry becomes 0; a NaN/Inf joint velocity (or position)
  makes the whole output the zero torque (nothing trustworthy to damp against).

Everything runs on preallocated arrays; :meth:`MasterEnvelope.apply` allocates nothing (its per-joint pass is
compiled: :mod:`exoframe._kernels.master_envelope`).
"""

from __future__ import annotations

import math

import numpy as np

from exoframe._kernels.common import entry, float64_shaped
from exoframe._kernels.master_envelope import (  # noqa: F401 - the status bits, re-exported
    ACCEL_LIMIT,
    DDQ_EST,
    DQ_PREV,
    NONFINITE_STATE,
    NONFINITE_TORQUE,
    OK,
    SPEED_LIMIT,
    STATE_ROWS,
    TORQUE_CLIPPED,
    envelope_pass,
)
from exoframe.exo.geometry import MOTOR_PEAK_NM

#: paper's limits
TORQUE_FRACTION = 0.8
SPEED_MAX_RAD_S = math.radians(120.0)
ACCEL_MAX_RAD_S2 = 3.6

STATUS_NAMES = {TORQUE_CLIPPED: "torque_clipped", SPEED_LIMIT: "speed_limit", ACCEL_LIMIT: "accel_limit",
                NONFINITE_TORQUE: "nonfinite_torque", NONFINITE_STATE: "nonfinite_state"}


def status_names(status: int) -> list[str]:
    """The names of the bits set in an :meth:`MasterEnvelope.apply` status (for logs and tests)."""
    return [name for bit, name in STATUS_NAMES.items() if status & bit]


def envelope_torque_max_nm(physiological_max_nm, motor_peak_nm=MOTOR_PEAK_NM) -> np.ndarray:
    """Per-joint torque bound, N m: ``min(0.8 * physiological maximum, motor peak)``."""
    phys = np.asarray(physiological_max_nm, dtype=float)
    motor = np.asarray(motor_peak_nm, dtype=float)
    if phys.shape != motor.shape:
        raise ValueError(f"physiological maxima {phys.shape} and motor peaks {motor.shape} differ in length")
    if not (np.all(np.isfinite(phys)) and np.all(phys > 0) and np.all(np.isfinite(motor)) and np.all(motor > 0)):
        raise ValueError(f"torque maxima must be finite and > 0 N m; got physiological {phys.tolist()}, "
                         f"motor {motor.tolist()}")
    return np.minimum(TORQUE_FRACTION * phys, motor)


class MasterEnvelope:
    """The master-side envelope for one operator.

    Args:
        profile: the operator's :class:`~exoframe.profile.Profile` (``limits.physiological_max_nm``;
            ``safety``, a :class:`exoframe.safety.config.SafetyConfig`).
        dt_s: tick period, s.
        motor_peak_nm: the motors' peak torques, N m (7,).
        config: a :class:`~exoframe.safety.config.SafetyConfig`; default: ``profile.safety``.

    Attributes:
        tau_max_nm: per-joint torque bound (7,), N m.
        dq_max_rad_s, ddq_max_rad_s2: the speed / acceleration limits, per joint (7,).
        kd_nm_s_per_rad: the limit damping gains (7,), N m s/rad.
    """

    def __init__(self, profile, dt_s: float, motor_peak_nm=MOTOR_PEAK_NM, config=None) -> None:
        from exoframe.safety.config import SafetyConfig

        if not (dt_s > 0 and math.isfinite(dt_s)):
            raise ValueError(f"dt_s must be a finite period > 0 s, got {dt_s!r}")
        cfg = config if config is not None else profile.safety
        if not isinstance(cfg, SafetyConfig):
            raise TypeError(f"config must be a SafetyConfig, got {type(cfg).__name__}")
        self.config = cfg
        m = cfg.master
        self.dt_s = float(dt_s)
        self.tau_max_nm = envelope_torque_max_nm(profile.limits.physiological_max_nm, motor_peak_nm)
        n = self.tau_max_nm.shape[0]
        self.n = n
        self._shape = (n,)
        self.dq_max_rad_s = np.full(n, math.radians(m.speed_max_deg_s))
        self.ddq_max_rad_s2 = np.full(n, m.accel_max_rad_s2)
        self.dq_soft_rad_s = m.soft_fraction * self.dq_max_rad_s
        self.ddq_soft_rad_s2 = m.soft_fraction * self.ddq_max_rad_s2
        # damping that, at the speed limit, equals damping_fraction of the joint's torque bound
        self.kd_nm_s_per_rad = m.damping_fraction * self.tau_max_nm / self.dq_max_rad_s
        self.kd_safe_nm_s_per_rad = m.safe_damping_fraction * self.tau_max_nm / self.dq_max_rad_s
        self._inv_v_band = 1.0 / (self.dq_max_rad_s - self.dq_soft_rad_s)
        self._inv_a_band = 1.0 / (self.ddq_max_rad_s2 - self.ddq_soft_rad_s2)
        # first-order low-pass on the finite difference: y += a (x - y), a = dt / (RC + dt)
        rc = 1.0 / (2.0 * math.pi * m.accel_filter_hz)
        self._alpha = self.dt_s / (rc + self.dt_s)
        self._inv_dt = 1.0 / self.dt_s
        self._neg_tau_max = -self.tau_max_nm
        self._zeros = np.zeros(n)
        # per-joint constants and the filter state, laid out for the compiled pass (rows named there)
        self._par = np.vstack([self.tau_max_nm, self.dq_max_rad_s, self.dq_soft_rad_s, self._inv_v_band,
                               self.ddq_max_rad_s2, self.ddq_soft_rad_s2, self._inv_a_band, self.kd_nm_s_per_rad])
        self._state = np.zeros((STATE_ROWS, n))
        self._ddq, self._dq_prev = self._state[DDQ_EST], self._state[DQ_PREV]
        self._pass = entry(envelope_pass)  # apply() checks the dtypes of the arrays it is given
        self.reset()

    def reset(self, dq_rad_s=None) -> None:
        """Forget the acceleration estimate (start of a session, after a re-enable)."""
        self._ddq[:] = 0.0
        if dq_rad_s is not None and math.isfinite(float(np.dot(dq_rad_s, self._zeros))):
            self._dq_prev[:] = dq_rad_s
            self._primed = True
        else:
            self._primed = False

    @property
    def ddq_est_rad_s2(self) -> np.ndarray:
        """The filtered joint-acceleration estimate (7,), rad/s^2 (a copy)."""
        return np.array(self._ddq)

    # ------------------------------------------------------------------------------------------------
    def apply(self, q_rad: np.ndarray, dq_rad_s: np.ndarray, tau_in_nm: np.ndarray,
              tau_out_nm: np.ndarray) -> int:
        """Write the enveloped version of ``tau_in_nm`` into ``tau_out_nm`` (7,), N m; return a status bitmask.

        ``tau_in_nm`` and ``tau_out_nm`` may be the same array. Status 0 means the request passed
        unchanged; see the module constants (``TORQUE_CLIPPED``, ``SPEED_LIMIT``, ``ACCEL_LIMIT``,
        ``NONFINITE_TORQUE``, ``NONFINITE_STATE``).
        """
        if not float64_shaped(self._shape, q_rad, dq_rad_s, tau_in_nm, tau_out_nm):
            raise TypeError(f"MasterEnvelope.apply takes float64 numpy arrays of shape {self._shape} "
                            f"(q, dq, tau_in, tau_out)")
        status = self._pass(q_rad, dq_rad_s, tau_in_nm, tau_out_nm, self._par, self._state, self._primed,
                            self._alpha, self._inv_dt)
        self._primed = status != NONFINITE_STATE
        return status

    def safe_torque(self, dq_rad_s: np.ndarray, gravity_nm: np.ndarray, tau_out_nm: np.ndarray,
                    gravity_comp: bool) -> np.ndarray:
        """The master safe state into ``tau_out_nm``: zero torque (plus ``gravity_nm`` if ``gravity_comp``)
        plus viscous damping ``-kd_safe * dq``, clipped to the envelope. Non-finite inputs are dropped.
        """
        z = self._zeros
        if math.isfinite(float(np.dot(dq_rad_s, z))):
            np.multiply(self.kd_safe_nm_s_per_rad, dq_rad_s, out=tau_out_nm)
            np.negative(tau_out_nm, out=tau_out_nm)
        else:
            tau_out_nm[:] = 0.0
        if gravity_comp and math.isfinite(float(np.dot(gravity_nm, z))):
            tau_out_nm += gravity_nm
        np.clip(tau_out_nm, self._neg_tau_max, self.tau_max_nm, out=tau_out_nm)
        return tau_out_nm
