"""End-effector position and positional Jacobian of the slave, for the QP safety filter.

:class:`EEKinematics` wraps a pinocchio model of the slave's chain (:class:`exoframe.ik.arm_model.ArmModel`,
built from the slave's ``urdf_path`` / ``ee_frame`` / ``joint_names``) as the callable the filter expects:
``kin(q_rad, jac_out (3, n), pos_out (3,))``, both expressed in the slave's base frame.
"""

from __future__ import annotations

import numpy as np


class EEKinematics:
    """``__call__(q, jac_out, pos_out)``: positional Jacobian (3, n) m/rad and position (3,) m, base frame."""

    def __init__(self, arm) -> None:
        import pinocchio as pin

        self._pin = pin
        self.arm = arm
        self.model, self.data = arm.model, arm.data
        self.fid = arm.ee_frame_id
        self.n = arm.n_dof
        self._R_bt = np.ascontiguousarray(arm.base_pose.rotation.T)
        self._p_b = np.array(arm.base_pose.translation)
        self._frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        self._tmp = np.zeros(3)

    @classmethod
    def from_slave(cls, slave) -> "EEKinematics":
        """Build from a :class:`~exoframe.kinds.slave.SlaveRobot` (its URDF, frames and joint names)."""
        from exoframe.ik.arm_model import ArmModel

        return cls(ArmModel.from_slave(slave))

    def __call__(self, q_rad: np.ndarray, jac_out: np.ndarray, pos_out: np.ndarray) -> None:
        pin = self._pin
        J = pin.computeFrameJacobian(self.model, self.data, q_rad, self.fid, self._frame)
        M = pin.updateFramePlacement(self.model, self.data, self.fid)
        np.dot(self._R_bt, J[:3], out=jac_out)
        np.subtract(M.translation, self._p_b, out=self._tmp)
        np.dot(self._R_bt, self._tmp, out=pos_out)
