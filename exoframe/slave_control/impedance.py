"""The one Cartesian impedance law every torque-controlled slave runs (pybullet, Franka, MuJoCo).

    tau = J^T (K e + D J (dq_target - dq)) + N (k_ns (q_posture - q) - d_ns dq) + bias,
                                                                      then torque-rate and torque clamps

``e`` = [target_pos - ee_pos; log(q_target q_ee^-1)] is the pose error in the base frame (m, rad: a rotation
vector from a proper quaternion log), ``J`` the 6 x n base-frame Jacobian of the end-effector (linear rows on
top), ``N = I - J^T (J J^T + d I)^-1 J`` the null-space projector and ``bias`` what the engine compensates
from its own model (pybullet: gravity + Coriolis from inverse dynamics; Franka: Coriolis only, libfranka adds
gravity itself). The law is Franka's ``cartesian_impedance_example_controller`` (franka_ros), with the
quaternion log instead of its small-angle ``(x, y, z)`` part, a damped null-space projector and, optionally,
the damping acting on the velocity error against the target's joint rate ``dq_target`` (J dq_target: the
target's twist to first order), so a moving target is followed without the lag ``D v / K`` that damping on
the measured velocity alone costs (``dq_target`` omitted: zero, Franka's example exactly).

The engine supplies J and the bias, so the law knows nothing of pybullet or libfranka. Built once for n
joints with its buffers; :meth:`CartesianImpedance.compute` is one compiled call per tick.

Sign convention: with ``e`` the target minus the measured pose, a displacement ``-delta`` of the hand from
its target (pushed away by an external force ``F`` on the robot) gives a restoring wrench ``K delta``; in a
static push the hand settles where ``K (target - p) = -F``, i.e. ``p - target = F / K`` per axis.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from exoframe._kernels.common import entry, float64_shaped
from exoframe.exceptions import ConfigError

#: the status bits of a tick (:meth:`CartesianImpedance.tick`, :func:`limit_torque`): the compiled pass's own
#: (:mod:`exoframe._kernels.slave_impedance`, whose values tests/unit/test_slave_impedance.py checks these
#: against). Here as numbers so that importing this module loads no compiled pass: they load when a law is
#: built or a function below first runs (~30 ms of set-up that a position-mode run never uses)
STATUS_OK, STATUS_RATE_LIMITED, STATUS_TORQUE_LIMITED, STATUS_NONFINITE, STATUS_SINGULAR = 0, 1, 2, 4, 8

__all__ = [
    "PANDA_TORQUE_MAX_NM",
    "PANDA_TORQUE_RATE_MAX_NM_S",
    "STATUS_NONFINITE",
    "STATUS_OK",
    "STATUS_RATE_LIMITED",
    "STATUS_SINGULAR",
    "STATUS_TORQUE_LIMITED",
    "CartesianImpedance",
    "ImpedanceConfig",
    "limit_torque",
    "nullspace_project",
    "pose_error",
]

#: Franka Panda joint torque limits tau_j,max, N m (Franka Control Interface documentation, "Robot and
#: interface specifications": 87, 87, 87, 87, 12, 12, 12 N m)
PANDA_TORQUE_MAX_NM = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
#: Franka Panda joint torque-rate limits dtau_j,max, N m/s (same table: 1000 N m/s on every joint; franka_ros'
#: example controllers saturate at delta_tau_max = 1.0 N m per 1 ms sample, the same value)
PANDA_TORQUE_RATE_MAX_NM_S = (1000.0,) * 7

#: null-space projector damping d (added to J J^T), m^2: keeps N bounded at a singularity and is far below
#: J J^T's smallest eigenvalue in a usable posture (~1e-2 m^2 for a Panda away from singular poses)
NULLSPACE_DAMPING = 1e-6


class ImpedanceConfig(BaseModel):
    """Gains and limits of :class:`CartesianImpedance`.

    Defaults: franka_ros ``cartesian_impedance_example_controller`` (its dynamic-reconfigure defaults,
    ``compliance_param.cfg``: translational stiffness 200 N/m, rotational 10 N m/rad, null-space stiffness 0.5
    N m/rad; damping ``2 sqrt(K)``, i.e. damping ratio 1 for a unit mass) and the Panda datasheet's torque and
    torque-rate limits (:data:`PANDA_TORQUE_MAX_NM`, :data:`PANDA_TORQUE_RATE_MAX_NM_S`). Another arm passes
    its own limits (one per joint).
    """

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    translational_stiffness_n_m: list[float] = Field(
        default=[200.0, 200.0, 200.0], min_length=3, max_length=3,
        description="Cartesian stiffness along base x, y, z, N/m (Franka example: 200, range 0-400)")
    rotational_stiffness_nm_rad: list[float] = Field(
        default=[10.0, 10.0, 10.0], min_length=3, max_length=3,
        description="rotational stiffness about base x, y, z, N m/rad (Franka example: 10, range 0-30)")
    damping_ratio: float = Field(
        default=1.0, ge=0.0, le=4.0, description="damping D = 2 zeta sqrt(K) per axis (unit-mass critical "
        "damping at 1, as Franka's example); unused for an axis set in translational/rotational_damping")
    translational_damping_n_s_m: list[float] | None = Field(
        default=None, min_length=3, max_length=3, description="explicit damping along x, y, z, N s/m")
    rotational_damping_nm_s_rad: list[float] | None = Field(
        default=None, min_length=3, max_length=3, description="explicit damping about x, y, z, N m s/rad")
    nullspace_stiffness_nm_rad: float = Field(
        default=0.5, ge=0.0, le=100.0,
        description="posture stiffness in the task's null space, N m/rad (Franka example: 0.5, range 0-100); "
        "damping 2 sqrt of it")
    torque_max_nm: list[float] = Field(
        default=list(PANDA_TORQUE_MAX_NM), min_length=1, description="joint torque limits, N m (one per joint)")
    torque_rate_max_nm_s: list[float] = Field(
        default=list(PANDA_TORQUE_RATE_MAX_NM_S), min_length=1,
        description="joint torque-rate limits, N m/s (one per joint)")

    @model_validator(mode="after")
    def _positive(self) -> ImpedanceConfig:
        for name in ("translational_stiffness_n_m", "rotational_stiffness_nm_rad", "translational_damping_n_s_m",
                     "rotational_damping_nm_s_rad"):
            v = getattr(self, name)
            if v is not None and any(x < 0.0 for x in v):
                raise ValueError(f"{name} = {v}: every entry must be >= 0")
        for name in ("torque_max_nm", "torque_rate_max_nm_s"):
            v = getattr(self, name)
            if any(not x > 0.0 for x in v):
                raise ValueError(f"{name} = {v}: every entry must be > 0")
        if len(self.torque_max_nm) != len(self.torque_rate_max_nm_s):
            raise ValueError(f"torque_max_nm has {len(self.torque_max_nm)} entries, torque_rate_max_nm_s "
                             f"{len(self.torque_rate_max_nm_s)}: one per joint each")
        return self

    def stiffness6(self) -> np.ndarray:
        """K (6,): [N/m x3, N m/rad x3]."""
        return np.array(self.translational_stiffness_n_m + self.rotational_stiffness_nm_rad, dtype=float)

    def damping6(self) -> np.ndarray:
        """D (6,): [N s/m x3, N m s/rad x3], explicit values where given, else 2 zeta sqrt(K)."""
        d = 2.0 * self.damping_ratio * np.sqrt(self.stiffness6())
        if self.translational_damping_n_s_m is not None:
            d[:3] = self.translational_damping_n_s_m
        if self.rotational_damping_nm_s_rad is not None:
            d[3:] = self.rotational_damping_nm_s_rad
        return d


def pose_error(ee_pos_m, ee_quat_xyzw, target_pos_m, target_quat_xyzw) -> np.ndarray:
    """The pose error e (6,) = [target - position (m); log(q_target q_ee^-1) (rad, rotation vector, base
    frame)]: the rotation taking the end-effector's orientation onto the target's, by the shorter way."""
    from exoframe._kernels.slave_impedance import pose_error_into

    out = np.zeros(6)
    pose_error_into(*(np.asarray(a, dtype=float) for a in (ee_pos_m, ee_quat_xyzw, target_pos_m, target_quat_xyzw)),
                    out)
    return out


def nullspace_project(jacobian_6xn, tau0_nm, damping: float = NULLSPACE_DAMPING) -> np.ndarray:
    """(I - J^T (J J^T + damping I)^-1 J) tau0: the part of ``tau0`` that exerts no end-effector wrench."""
    from exoframe._kernels.slave_impedance import nullspace_project_into

    jac = np.asarray(jacobian_6xn, dtype=float)
    out = np.zeros(jac.shape[1])
    if jac.shape[0] != 6 or not nullspace_project_into(jac, float(damping), np.asarray(tau0_nm, dtype=float),
                                                       np.zeros((6, 6)), np.zeros(6), out):
        raise ValueError(f"nullspace_project: J must be 6 x n with J J^T + {damping} I positive definite")
    return out


def limit_torque(tau_nm, tau_prev_nm, torque_max_nm, torque_rate_max_nm_s, dt_s: float) -> tuple[np.ndarray, int]:
    """``tau`` clamped first to ``tau_prev +- rate dt`` then to ``+-torque_max``; with the status bits."""
    from exoframe._kernels.slave_impedance import limit_torque_into

    tau = np.array(tau_nm, dtype=float)
    st = limit_torque_into(*(np.asarray(a, dtype=float) for a in (tau_prev_nm, torque_max_nm,
                                                                  torque_rate_max_nm_s)), float(dt_s), tau)
    return tau, int(st)


class CartesianImpedance:
    """The Cartesian impedance law for an n-joint arm, built once, run per tick (see the module docstring).

    Args:
        config: gains and limits; its torque limits must have one entry per joint.
        n_joints: n.
        dt_s: tick period, s (the torque-rate clamp's step is ``rate x dt``).

    Raises:
        ConfigError: the limits do not have n entries, or ``dt_s`` is not a positive finite number.
    """

    def __init__(self, config: ImpedanceConfig, n_joints: int, dt_s: float) -> None:
        if len(config.torque_max_nm) != n_joints:
            raise ConfigError(f"ImpedanceConfig.torque_max_nm has {len(config.torque_max_nm)} entries; the arm has "
                              f"{n_joints} joints (give one limit per joint)")
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ConfigError(f"CartesianImpedance: dt_s = {dt_s}; allowed: a positive tick period in s")
        self.config = config
        self.n = n = int(n_joints)
        self.dt_s = float(dt_s)
        self.stiffness6 = config.stiffness6()
        self.damping6 = config.damping6()
        k_ns = config.nullspace_stiffness_nm_rad
        self._par = np.concatenate([self.stiffness6, self.damping6,
                                    [k_ns, 2.0 * math.sqrt(k_ns), NULLSPACE_DAMPING, self.dt_s]])
        self.stiffness6, self.damping6 = self._par[:6], self._par[6:12]  # views: what the tick uses
        self.torque_max_nm = np.array(config.torque_max_nm, dtype=float)
        self.torque_rate_max_nm_s = np.array(config.torque_rate_max_nm_s, dtype=float)
        self.tau_prev_nm = np.zeros(n)
        self._e6 = np.zeros(6)
        self._w66 = np.zeros((6, 6))
        self._w6 = np.zeros(6)
        self._wn = np.zeros(n)
        self._zero_n = np.zeros(n)
        from exoframe._kernels.slave_impedance import impedance_tick

        self._tick = entry(impedance_tick)
        self._n_shape = (n,)
        self._j_shape = (6, n)

    @property
    def task_wrench6(self) -> np.ndarray:
        """The last tick's task wrench K e + D J (dq_target - dq) (6,), N and N m (a view, overwritten every
        tick)."""
        return self._e6

    def set_stiffness(self, stiffness6) -> None:
        """Change K (6,) (N/m x3, N m/rad x3) in place, e.g. to zero to stop pushing; the damping stays."""
        k = np.asarray(stiffness6, dtype=float)
        if k.shape != (6,) or not np.all(np.isfinite(k)) or np.any(k < 0):
            raise ValueError(f"set_stiffness: K must be 6 finite values >= 0, got {stiffness6!r}")
        self._par[:6] = k

    def reset(self, tau_nm: np.ndarray) -> None:
        """Start the torque-rate clamp from ``tau_nm`` (n,), N m (the torque the joints hold now, e.g. the bias
        at start so the arm is not dropped by the rate limit)."""
        self.tau_prev_nm[:] = tau_nm

    def compute(self, q_rad, dq_rad_s, ee_pos_m, ee_quat_xyzw, target_pos_m, target_quat_xyzw, q_posture_rad,
                jacobian_6xn, bias_torque_nm, out_tau_nm, dq_target_rad_s=None) -> int:
        """One tick: joint torques into ``out_tau_nm`` (n,), N m; returns the status bits (``STATUS_*``).

        Args:
            q_rad: joint positions (n,), rad.
            dq_rad_s: joint velocities (n,), rad/s.
            ee_pos_m: measured end-effector position in the base frame (3,), m.
            ee_quat_xyzw: measured orientation (4,), x, y, z, w.
            target_pos_m: target position (3,), m.
            target_quat_xyzw: target orientation (4,).
            q_posture_rad: null-space posture target (n,), rad.
            jacobian_6xn: base-frame end-effector Jacobian (6, n), linear rows first.
            bias_torque_nm: torque the engine compensates (n,), N m (gravity + Coriolis, or Coriolis only).
            out_tau_nm: output (n,), N m.
            dq_target_rad_s: the target's joint rate (n,), rad/s: damping acts on J (dq_target - dq); None:
                zero (damping on the measured velocity, as Franka's example).

        Returns:
            0 (``STATUS_OK``) or a sum of ``STATUS_RATE_LIMITED``, ``STATUS_TORQUE_LIMITED``,
            ``STATUS_SINGULAR`` (posture torque dropped), ``STATUS_NONFINITE`` (an input is NaN/inf: the last
            command is repeated).

        Raises:
            TypeError: an argument is not a float64 array of its shape.
        """
        ns, js = self._n_shape, self._j_shape
        if dq_target_rad_s is None:
            dq_target_rad_s = self._zero_n
        if not (float64_shaped(ns, q_rad, dq_rad_s, q_posture_rad, bias_torque_nm)
                and float64_shaped(ns, out_tau_nm, dq_target_rad_s)
                and float64_shaped((3,), ee_pos_m, target_pos_m) and float64_shaped((4,), ee_quat_xyzw,
                                                                                    target_quat_xyzw)
                and float64_shaped(js, jacobian_6xn)):
            raise TypeError(f"CartesianImpedance.compute takes float64 arrays: joints {ns}, positions (3,), "
                            f"quaternions (4,), the Jacobian {js}")
        return self._tick(q_rad, dq_rad_s, ee_pos_m, ee_quat_xyzw, target_pos_m, target_quat_xyzw, q_posture_rad,
                          jacobian_6xn, bias_torque_nm, dq_target_rad_s, self._par, self.torque_max_nm,
                          self.torque_rate_max_nm_s, self.tau_prev_nm, self._e6, self._w66, self._w6, self._wn,
                          out_tau_nm)
