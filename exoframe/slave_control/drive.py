"""The engine-independent half of a simulated slave's impedance mode: :class:`ImpedanceDrive`.

Every torque-controlled slave runs the same sequence around :class:`~exoframe.slave_control.CartesianImpedance`:
the commanded joints (the safety-shaped command) are the target pose, through the arm's compiled chain, and
the null-space posture; their rate is the target velocity the damping acts against; the torque-rate clamp
starts from the bias the joints hold at start, so the arm is not dropped; the gains and limits are the
profile's, with the URDF's effort limits where it gives none (:func:`impedance_config_for`). This class holds
that state and those steps; an engine's subclass implements only :meth:`ImpedanceDrive.measure` (the joint
state, the end-effector pose, the base-frame Jacobian and the bias torque from its own model) and writes
:attr:`ImpedanceDrive.tau` to its joints.
"""

from __future__ import annotations

import numpy as np

from exoframe.exceptions import StartupError
from exoframe.slave_control.impedance import PANDA_TORQUE_RATE_MAX_NM_S, CartesianImpedance, ImpedanceConfig

__all__ = ["ImpedanceDrive", "impedance_config_for"]


def impedance_config_for(config: ImpedanceConfig | None, effort_max_nm) -> ImpedanceConfig:
    """The impedance config a slave runs: ``config`` (None: :class:`ImpedanceConfig`'s defaults), with the
    arm's effort limits ``effort_max_nm`` (n,), N m, as its torque limits and the Panda's 1000 N m/s torque
    rate on every joint, wherever ``config`` does not set them itself.

    Args:
        config: the profile's impedance gains and limits, or None.
        effort_max_nm: the arm's joint effort limits (its URDF's), N m, one per joint.

    Returns:
        The config with one torque and one torque-rate limit per joint.
    """
    cfg = config or ImpedanceConfig()
    n = len(effort_max_nm)
    update = {}
    if "torque_max_nm" not in cfg.model_fields_set:
        update["torque_max_nm"] = [float(x) for x in effort_max_nm]
    if "torque_rate_max_nm_s" not in cfg.model_fields_set:
        update["torque_rate_max_nm_s"] = [PANDA_TORQUE_RATE_MAX_NM_S[0]] * n
    return cfg.model_copy(update=update) if update else cfg


class ImpedanceDrive:
    """One arm's Cartesian impedance mode: the law, its per-tick buffers, the target and the start.

    Per tick the slave calls :meth:`set_target` from its ``command`` (and ``hold``); per physics step
    :meth:`compute` (the engine's :meth:`measure`, then the law) and applies :attr:`tau`. Every buffer is
    allocated here, once; the per-tick calls allocate nothing.

    Args:
        config: gains and limits, one torque limit per joint (:func:`impedance_config_for`).
        n_joints: n.
        dt_s: the period the law runs at, s (the torque-rate clamp's step): the physics step.
        chain_pose: the arm's :class:`exoframe.kinematics.ChainPose` in the base frame (the target's pose);
            None when the arm has no all-revolute compiled chain.
        q_rad, dq_rad_s: arrays (n,) the engine keeps the measured joints in (e.g. views of its own state);
            None: new buffers that :meth:`measure` fills.
        plugin: the slave plugin's name, for the error message.

    Raises:
        StartupError: ``chain_pose`` is None.
        ConfigError: the limits do not have n entries, or ``dt_s`` is not a positive period.

    Attributes:
        law: the :class:`CartesianImpedance`.
        q, dq: measured joints (n,), rad, rad/s; ee_pos (3,), m, ee_quat (4,), x y z w: the measured pose in
            the base frame; jac: base-frame Jacobian (6, n), linear rows first; bias: the torque the engine
            compensates (n,), N m. :meth:`measure` fills these.
        q_target, dq_target: the commanded joints and rate (n,); target_pos, target_quat: their pose.
        tau: the last torques (n,), N m; status: the law's last status bits (``STATUS_*``).
    """

    def __init__(self, config: ImpedanceConfig, n_joints: int, dt_s: float, chain_pose,
                 q_rad: np.ndarray | None = None, dq_rad_s: np.ndarray | None = None, plugin: str = "slave") -> None:
        if chain_pose is None:
            raise StartupError(f"{plugin}: control_mode = \"impedance\" needs an all-revolute arm chain (the "
                               "target's pose comes from the compiled chain)")
        n = int(n_joints)
        self.law = CartesianImpedance(config, n, dt_s)
        self.q = np.zeros(n) if q_rad is None else q_rad
        self.dq = np.zeros(n) if dq_rad_s is None else dq_rad_s
        self.q_target = np.zeros(n)
        self.dq_target = np.zeros(n)
        self.ee_pos = np.zeros(3)
        self.ee_quat = np.array([0.0, 0.0, 0.0, 1.0])
        self.target_pos = np.zeros(3)
        self.target_quat = np.array([0.0, 0.0, 0.0, 1.0])
        self.jac = np.zeros((6, n))
        self.bias = np.zeros(n)
        self.tau = np.zeros(n)
        self.status = 0
        self._pose_target = chain_pose.bind(self.q_target, self.target_pos, self.target_quat)

    def set_target(self, q_cmd_rad: np.ndarray, dq_cmd_rad_s: np.ndarray | None = None) -> None:
        """The commanded joints (n,), rad: the target pose and the null-space posture; and their rate (n,),
        rad/s (None: at rest). Once a tick, from the slave's ``command`` and ``hold``."""
        self.q_target[:] = q_cmd_rad
        if dq_cmd_rad_s is None:
            self.dq_target.fill(0.0)
        else:
            self.dq_target[:] = dq_cmd_rad_s
        self._pose_target()

    def measure(self) -> None:
        """Fill :attr:`q`, :attr:`dq`, :attr:`ee_pos`, :attr:`ee_quat`, :attr:`jac` and :attr:`bias` from the
        engine's current state (the engine's subclass implements this)."""
        raise NotImplementedError

    def solve(self) -> np.ndarray:
        """The law on the buffers as they are: the torques into :attr:`tau` (n,), N m, returned."""
        self.status = self.law.compute(self.q, self.dq, self.ee_pos, self.ee_quat, self.target_pos,
                                       self.target_quat, self.q_target, self.jac, self.bias, self.tau,
                                       self.dq_target)
        return self.tau

    def compute(self) -> np.ndarray:
        """One physics step's torques: :meth:`measure`, then :meth:`solve`; :attr:`tau` (n,), N m."""
        self.measure()
        return self.solve()

    def start(self, q_cmd_rad: np.ndarray) -> None:
        """Target the start joints and start the torque-rate clamp at the current bias (the arm holds
        against gravity from the first step instead of being dropped by the rate limit)."""
        self.set_target(q_cmd_rad)
        self.measure()
        self.law.reset(self.bias)
