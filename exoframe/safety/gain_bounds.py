"""The gains the discrete master law is stable with: bounds derived from the lightest the worn device can be.

The master law (eq. 16) is a spring-damper ``kp (q_d - q) + kd (dq_d - dq)`` whose torque is computed from one
reading and held for the tick (period ``dt``). On a joint of effective inertia ``I`` (the inverse of the joint's
diagonal entry of ``M(q)^-1``: how much that joint accelerates under its own torque with the others free), the
sampled loop ``v+ = v + dt/I (-kp x - kd v)``, ``x+ = x + dt v+`` has the characteristic polynomial
``z^2 - (2 - a - b) z + (1 - b)`` with ``a = kp dt^2 / I`` and ``b = kd dt / I``. Jury's test gives its
stability region:

* ``b < 2``:  ``kd < 2 I / dt``;
* ``a < 4 - 2 b``:  ``kp < (4 I - 2 kd dt) / dt^2`` (and ``a, b > 0``).

The envelope's limit damping acts on top of the law's ``kd`` at the speed limit, so the envelope caps its own
damping so that the sum stays inside ``b < 2`` with :data:`DAMPING_MARGIN` to spare
(:func:`envelope_damping_cap`), and the safe state's damping alone at ``b <= 1``.

``I`` is the smallest over the device's posture range and the mechanism's adjustable lengths, with no hand on
the handle: the operator's hand (de Leva 1996: 0.3-0.6 kg across adult body masses; tested 0-1 kg) and the cuffs
(in the exo model's mass properties) only add inertia, so a gain stable here is stable for every wearer. At
500 Hz (:data:`PROFILE_RATE_HZ`, the run's default; a slower run is checked again at its own rate when the
station is built) :func:`stability_bounds` gives, shoulder to wrist, ``kd < 2 I / dt``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

#: the rate a profile's gains are validated at, Hz (``exoframe run``'s default; the station checks its own rate)
PROFILE_RATE_HZ = 500.0
#: postures sampled (seeded, uniform over the joint range) for the smallest effective inertia
POSTURE_SAMPLES = 400
#: the sum of the law's and the envelope's damping stays at b <= 2 - DAMPING_MARGIN
DAMPING_MARGIN = 0.1
#: the safe state's damping alone: b <= SAFE_DAMPING_RATIO (deadbeat at 1: fastest decay without ringing)
SAFE_DAMPING_RATIO = 1.0


#: :func:`compute_min_effective_inertia`'s result, rounded down to 3 significant digits (kg m^2, shoulder to
#: wrist); a test recomputes it, so it stays what the model gives (the profile check needs no model build)
MIN_EFFECTIVE_INERTIA_KG_M2 = (0.00319, 0.0820, 0.00100, 0.00926, 0.000391, 0.000487, 0.000322)


def min_effective_inertia() -> tuple[float, ...]:
    """The smallest effective inertia of each joint, kg m^2 (7,): :data:`MIN_EFFECTIVE_INERTIA_KG_M2`."""
    return MIN_EFFECTIVE_INERTIA_KG_M2


@lru_cache(maxsize=1)
def compute_min_effective_inertia() -> tuple[float, ...]:
    """The smallest effective inertia of each joint, kg m^2 (7,): ``1 / max (M(q)^-1)_ii`` over the joint range
    (home posture plus :data:`POSTURE_SAMPLES` seeded postures) of the exo at its shortest adjustable lengths,
    without a hand."""
    from exoframe.exo.geometry import FOREARM_RANGE_MM, UPPER_ARM_RANGE_MM
    from exoframe.exo.model import ExoModel

    arm = ExoModel(UPPER_ARM_RANGE_MM[0], FOREARM_RANGE_MM[0])
    rng = np.random.default_rng(35)
    lo, hi = arm.q_min_rad, arm.q_max_rad
    worst = np.diag(np.linalg.inv(arm.mass_matrix(arm.home_q_rad)))
    for _ in range(POSTURE_SAMPLES):
        q = lo + rng.random(7) * (hi - lo)
        worst = np.maximum(worst, np.diag(np.linalg.inv(arm.mass_matrix(q))))
    return tuple(float(x) for x in 1.0 / worst)


def stability_bounds(dt_s: float, kd_nm_s_per_rad=None) -> tuple[np.ndarray, np.ndarray]:
    """``(kd_max, kp_max)`` per joint (7,), N m s/rad and N m/rad, at tick period ``dt_s``: the law is stable for
    ``kd < kd_max`` and ``kp < kp_max`` (``kp_max`` for the given ``kd``; without it, for ``kd = 0``)."""
    inertia = np.asarray(min_effective_inertia())
    kd = np.zeros(7) if kd_nm_s_per_rad is None else np.asarray(kd_nm_s_per_rad, dtype=float)
    kd_max = 2.0 * inertia / dt_s
    kp_max = np.maximum(0.0, 4.0 * inertia - 2.0 * kd * dt_s) / dt_s**2
    return kd_max, kp_max


def gain_errors(kp, kd, rate_hz: float) -> list[str]:
    """One message per gain outside the stable range at ``rate_hz`` (empty: all stable), naming the field and
    joint, the value, and the bound."""
    dt = 1.0 / rate_hz
    inertia = min_effective_inertia()
    kd_max, kp_max = stability_bounds(dt, kd)
    out = []
    for j in range(7):
        if not kd[j] < kd_max[j]:
            out.append(f"gains.kd_nm_s_per_rad[{j}] = {kd[j]:g} N m s/rad: the sampled master law is unstable at "
                       f"{rate_hz:g} Hz unless kd < 2 I/dt = {kd_max[j]:.4g} (I = {inertia[j]:.4g} kg m^2, the "
                       "joint's smallest effective inertia)")
        elif not kp[j] < kp_max[j]:
            out.append(f"gains.kp_nm_per_rad[{j}] = {kp[j]:g} N m/rad: the sampled master law is unstable at "
                       f"{rate_hz:g} Hz unless kp < (4 I - 2 kd dt)/dt^2 = {kp_max[j]:.4g} (I = {inertia[j]:.4g} "
                       f"kg m^2, kd = {kd[j]:g})")
    return out


def envelope_damping_cap(dt_s: float, kd_law_nm_s_per_rad) -> np.ndarray:
    """The most limit damping the envelope may add on top of the law's ``kd`` (7,), N m s/rad: the sum stays at
    ``b <= 2 - DAMPING_MARGIN`` on the lightest joint (never below 0)."""
    inertia = np.asarray(min_effective_inertia())
    kd = np.asarray(kd_law_nm_s_per_rad, dtype=float)
    return np.maximum(0.0, (2.0 - DAMPING_MARGIN) * inertia / dt_s - kd)


def safe_damping_cap(dt_s: float) -> np.ndarray:
    """The most damping the safe state may use alone (7,), N m s/rad: ``b <= SAFE_DAMPING_RATIO``."""
    return SAFE_DAMPING_RATIO * np.asarray(min_effective_inertia()) / dt_s
