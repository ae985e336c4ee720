"""The Franka slave's Cartesian impedance torque: :class:`exoframe.slave_control.CartesianImpedance` per 1 kHz cycle.

The law is the one every torque-controlled slave runs; here the engine parts are the Panda's: the measured
and the Ruckig-shaped reference joints' end-effector poses from the arm's compiled chain (the URDF the mapping
uses), the base-frame Jacobian from pinocchio, and libfranka's Coriolis torque as the bias (libfranka adds
gravity to every torque command itself, so the law must not).
"""

from __future__ import annotations

import numpy as np

from exoframe.kinematics import ArmModel, ChainPose, chain_from_arm, chain_in_frame
from exoframe.slave_control import CartesianImpedance, ImpedanceConfig
from exoframe_franka import panda_limits as L


class CartesianTorque:
    """Torques (7,) N m around the pose of the reference joints ``q_d``, posture ``q_d``.

    Args:
        arm: the Panda's reduced pinocchio model (:meth:`ArmModel.from_slave`).
        config: the impedance gains and limits (default: the Franka example's gains, the datasheet limits).
    """

    def __init__(self, arm: ArmModel, config: ImpedanceConfig) -> None:
        self.arm = arm
        self.law = CartesianImpedance(config, 7, L.CYCLE_S)
        pose = ChainPose(chain_in_frame(chain_from_arm(arm), arm.base_pose))
        self.q = np.zeros(7)
        self.q_d = np.zeros(7)
        self.ee_pos, self.ee_quat = np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0])
        self.target_pos, self.target_quat = np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0])
        self._pose_measured = pose.bind(self.q, self.ee_pos, self.ee_quat)
        self._pose_target = pose.bind(self.q_d, self.target_pos, self.target_quat)
        self.jac = np.zeros((6, 7))
        self._r_base = np.asarray(arm.base_pose.rotation).T.copy()  # world axes -> base axes
        self.status = 0

    def reset(self) -> None:
        """Start the torque-rate clamp from zero (libfranka's commanded torque excludes gravity)."""
        self.law.reset(np.zeros(7))

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """The base-frame end-effector Jacobian (6, 7) at ``q`` into :attr:`jac`, linear rows first."""
        import pinocchio as pin

        arm = self.arm
        pin.computeJointJacobians(arm.model, arm.data, q)
        pin.updateFramePlacements(arm.model, arm.data)
        jw = pin.getFrameJacobian(arm.model, arm.data, arm.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
        np.matmul(self._r_base, jw[:3], out=self.jac[:3])
        np.matmul(self._r_base, jw[3:], out=self.jac[3:])
        return self.jac

    def compute(self, q: np.ndarray, dq: np.ndarray, coriolis: np.ndarray, q_d: np.ndarray, dq_d: np.ndarray,
                out: np.ndarray) -> int:
        """One cycle: torques into ``out`` (7,), N m, without gravity, around the reference (q_d, dq_d: the
        damping acts on the velocity error against dq_d); returns the law's status bits."""
        self.q[:] = q
        self.q_d[:] = q_d
        self._pose_measured()
        self._pose_target()
        self.jacobian(self.q)
        self.status = self.law.compute(self.q, dq, self.ee_pos, self.ee_quat, self.target_pos, self.target_quat,
                                       self.q_d, self.jac, coriolis, out, dq_d)
        return self.status
