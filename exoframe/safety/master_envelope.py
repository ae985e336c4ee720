"""Operator-side safety envelope: every torque the master writes passes :meth:`MasterEnvelope.apply`.

Requirements (paper, "Requirements of design"): joint torque <= 80 % of the operator's physiological
maximum, joint speed <= 120 deg/s, joint acceleration <= 3.6 rad/s^2.

How the motion limits act (the exoskeleton cannot stop the human, it can only stop helping and resist):

* What the limits shape: the request is the device's own compensation (its gravity torque G(q), and friction
  compensation where a device model provides one: ``comp_nm``) plus the controller's addition
  ``tau - comp``. The speed and acceleration limits act on the addition only, never on the compensation:
  dropping the compensation would not slow the operator, it would drop the device's weight onto their arm.
  Without ``comp_nm`` the whole request counts as the addition.
* Torque: the request is clipped to ``tau_max_nm = min(0.8 * physiological_max, motor_peak)`` first and the
  total (compensation + shaped addition + damping) again last, so nothing (damping included) can leave the
  envelope.
* Speed: a weight ``w_v`` follows a linear ramp from 0 at ``soft_fraction * 120 deg/s`` to 1 at 120 deg/s,
  rising by at most :data:`WEIGHT_RISE_PER_S` and falling by at most :data:`WEIGHT_FALL_PER_S` per second (so
  a limit never toggles a torque from one tick to the next: engaging takes 50 ms, releasing 200 ms), and is 1
  whenever the speed is at or above the limit, whatever its history. The part of the
  addition that does positive work along the motion (``tau_i * dq_i > 0``) is scaled by ``1 - w_v`` -- at and
  above the limit the controller adds no energy in the direction of motion -- and a viscous torque
  ``-w * kd_i * dq_i`` is added (``w = max(w_v, w_a)``). Damping is dissipative (``tau * dq <= 0``).
* Acceleration: ``ddq`` is the slope of a least-squares line through the last :data:`ACCEL_WINDOW_S` of
  measured speeds. A fit over a window averages the motors' speed quantisation out (one DM4340 step,
  0.0049 rad/s, is 2.4 rad/s^2 as a one-tick difference at 500 Hz but 0.1 rad/s^2 over 50 ms); its lag is
  half the window (25 ms) and a constant acceleration is estimated exactly once the window has filled.
  A weight ``w_a`` follows the same kind of ramp up to 3.6 rad/s^2 at the same bounded rates; the part of the
  addition that pushes along the acceleration (``tau_i * ddq_i > 0``) is scaled by ``1 - w_a`` and the same
  damping acts. A one-tick speed change of more than ``RUNAWAY_FACTOR`` (10) times the limit (36 rad/s^2; no
  quantisation step and no operator's hand makes one) is a runaway or a blow: ``w_a`` is 1 at once.
* Non-finite inputs: a NaN/Inf requested torque entry becomes the compensation (0 without one), a NaN/Inf
  compensation entry 0; a NaN/Inf joint velocity (or position) makes the whole output the zero torque
  (nothing trustworthy to damp against).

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
    RING_HEAD,
    RUNAWAY_FACTOR,
    SPEED_LIMIT,
    STATE_ROWS,
    TORQUE_CLIPPED,
    W_A,
    W_V,
    envelope_pass,
)
from exoframe.exo.geometry import MOTOR_PEAK_NM

#: paper's limits
TORQUE_FRACTION = 0.8
SPEED_MAX_RAD_S = math.radians(120.0)
ACCEL_MAX_RAD_S2 = 3.6
#: the acceleration estimate's default fit window, s (its lag is half of it; ``[safety.master] accel_window_s``)
ACCEL_WINDOW_S = 0.05
#: the fastest a speed / acceleration weight may rise / fall, 1/s: a full rise takes 50 ms, a full fall 200 ms.
#: The slow fall matters: the limit's own damping changes the acceleration it reacts to, and a weight that
#: could fall as fast as it rises would pulse on and off at ~25 Hz (felt as a buzz) through that loop
WEIGHT_RISE_PER_S = 20.0
WEIGHT_FALL_PER_S = 5.0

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
        # ... capped where the sampled loop would ring on the lightest worn joint (exoframe.safety.gain_bounds):
        # the limit damping on top of the law's own kd, the safe state's alone
        from exoframe.safety.gain_bounds import envelope_damping_cap, safe_damping_cap

        gains = getattr(profile, "gains", None)
        kd_law = gains.kd_nm_s_per_rad if gains is not None else np.zeros(n)
        self.kd_nm_s_per_rad = np.minimum(m.damping_fraction * self.tau_max_nm / self.dq_max_rad_s,
                                          envelope_damping_cap(self.dt_s, kd_law)[:n])
        self.kd_safe_nm_s_per_rad = np.minimum(m.safe_damping_fraction * self.tau_max_nm / self.dq_max_rad_s,
                                               safe_damping_cap(self.dt_s)[:n])
        self._inv_v_band = 1.0 / (self.dq_max_rad_s - self.dq_soft_rad_s)
        self._inv_a_band = 1.0 / (self.ddq_max_rad_s2 - self.ddq_soft_rad_s2)
        # least-squares slope over the window: ddq = sum_k coef[k] dq[t - k dt], newest first
        nh = max(3, int(round(m.accel_window_s / self.dt_s)))
        x = np.arange(nh, dtype=float)[::-1]  # time of each age, in ticks, oldest = 0
        self._coef = (x - x.mean()) / (np.sum((x - x.mean()) ** 2) * self.dt_s)
        self.accel_window_n = nh
        self.accel_lag_s = 0.5 * (nh - 1) * self.dt_s
        self._hist = np.zeros((nh, n))
        self._ring = np.zeros(1, dtype=np.int64)
        self._inv_dt = 1.0 / self.dt_s
        self._rise_max = min(1.0, WEIGHT_RISE_PER_S * self.dt_s)
        self._fall_max = min(1.0, WEIGHT_FALL_PER_S * self.dt_s)
        self._neg_tau_max = -self.tau_max_nm
        self._zeros = np.zeros(n)
        # per-joint constants and the estimator state, laid out for the compiled pass (rows named there)
        self._par = np.vstack([self.tau_max_nm, self.dq_max_rad_s, self.dq_soft_rad_s, self._inv_v_band,
                               self.ddq_max_rad_s2, self.ddq_soft_rad_s2, self._inv_a_band, self.kd_nm_s_per_rad])
        self._state = np.zeros((STATE_ROWS, n))
        self._ddq, self._dq_prev = self._state[DDQ_EST], self._state[DQ_PREV]
        self._w_v, self._w_a = self._state[W_V], self._state[W_A]
        self._pass = entry(envelope_pass)  # apply() checks the dtypes of the arrays it is given
        from exoframe.safety.overspeed import OverspeedWatch

        #: the measured speed, watched against the same limits (master_overspeed, exoframe.safety.overspeed)
        self.overspeed = OverspeedWatch(self.dq_max_rad_s, self.dt_s)
        self.reset()

    def reset(self, dq_rad_s=None) -> None:
        """Forget the acceleration estimate (start of a session, after a re-enable).

        With a finite ``dq_rad_s`` (7,), rad/s, the fit window is filled with it (no acceleration) and the
        speed weights start at their values for that speed; without one the next :meth:`apply` does that.
        """
        self._ddq[:] = 0.0
        self._w_a[:] = 0.0
        self._ring[RING_HEAD] = 0
        if dq_rad_s is not None and math.isfinite(float(np.dot(dq_rad_s, self._zeros))):
            self._dq_prev[:] = dq_rad_s
            self._hist[:] = self._dq_prev
            av = np.abs(self._dq_prev)
            np.clip((av - self.dq_soft_rad_s) * self._inv_v_band, 0.0, 1.0, out=self._w_v)
            self._primed = True
        else:
            self._w_v[:] = 0.0
            self._primed = False

    @property
    def ddq_est_rad_s2(self) -> np.ndarray:
        """The joint-acceleration estimate (7,), rad/s^2: the window fit's slope (a copy)."""
        return np.array(self._ddq)

    # ------------------------------------------------------------------------------------------------
    def apply(self, q_rad: np.ndarray, dq_rad_s: np.ndarray, tau_in_nm: np.ndarray,
              tau_out_nm: np.ndarray, comp_nm: np.ndarray | None = None) -> int:
        """Write the enveloped version of ``tau_in_nm`` into ``tau_out_nm`` (7,), N m; return a status bitmask.

        ``comp_nm`` (7,), N m: the part of ``tau_in_nm`` that is the device's own compensation (its gravity
        torque, plus friction compensation if any); the speed and acceleration limits shape only
        ``tau_in_nm - comp_nm``. None: the whole request is shaped. ``tau_in_nm`` and ``tau_out_nm`` may be
        the same array. Status 0 means the request passed unchanged; see the module constants
        (``TORQUE_CLIPPED``, ``SPEED_LIMIT``, ``ACCEL_LIMIT``, ``NONFINITE_TORQUE``, ``NONFINITE_STATE``).
        """
        comp = self._zeros if comp_nm is None else comp_nm
        if not (float64_shaped(self._shape, q_rad, dq_rad_s, tau_in_nm, tau_out_nm)
                and float64_shaped(self._shape, comp)):
            raise TypeError(f"MasterEnvelope.apply takes float64 numpy arrays of shape {self._shape} "
                            f"(q, dq, tau_in, tau_out, comp)")
        status = self._pass(q_rad, dq_rad_s, tau_in_nm, comp, tau_out_nm, self._par, self._state, self._hist,
                            self._coef, self._ring, self._primed, self._rise_max, self._fall_max,
                            self._inv_dt)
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
