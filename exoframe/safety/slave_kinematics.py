"""End-effector position and positional Jacobian of the slave, for the QP safety filter.

:class:`EEKinematics` wraps a pinocchio model of the slave's chain (:class:`exoframe.kinematics.arm_model.ArmModel`,
built from the slave's ``urdf_path`` / ``ee_frame`` / ``joint_names``) as the callable the filter expects:
``kin(q_rad, jac_out (3, n), pos_out (3,))``, both expressed in the slave's base frame.
"""

from __future__ import annotations

import functools

import numpy as np

from exoframe._kernels.common import entry, float64_shaped
from exoframe._kernels.slave_kinematics import base_frame_jacobian, chain_base_jacobian
from exoframe.kinematics.chain import chain_from_arm, kinematics_work


def _check_arrays(n: int, q_rad, jac_out, pos_out) -> None:
    if not (float64_shaped((n,), q_rad) and float64_shaped((3, n), jac_out) and float64_shaped((3,), pos_out)):
        raise TypeError(f"EEKinematics takes float64 numpy arrays: q_rad ({n},), jac_out (3, {n}), pos_out (3,)")


class EEKinematics:
    """``__call__(q, jac_out, pos_out)``: positional Jacobian (3, n) m/rad and position (3,) m, base frame.

    With ``compiled_chain`` (default) a chain of revolute joints is evaluated in one compiled call
    (:mod:`exoframe.kinematics.chain`, read from the same pinocchio model); otherwise pinocchio computes it.
    """

    def __init__(self, arm, compiled_chain: bool = True) -> None:
        import pinocchio as pin

        self._pin = pin
        self.arm = arm
        self.model, self.data = arm.model, arm.data
        self.fid = arm.ee_frame_id
        self.n = arm.n_dof
        self._R_bt = np.ascontiguousarray(arm.base_pose.rotation.T)
        self._p_b = np.array(arm.base_pose.translation)
        if not arm.ee_on_serial_chain:
            raise ValueError("EEKinematics needs a serial chain with the end-effector on its last joint")
        self._j_world = self.data.J  # views of pinocchio's data, filled in place each call
        self._p_world = self.data.oMf[self.fid].translation
        self._kernel = base_frame_jacobian
        self._chain = chain_from_arm(arm) if compiled_chain else None
        self._chain_jacobian = entry(chain_base_jacobian)  # __call__ checks the arrays it is given
        self._kin = kinematics_work(self.n)

    @classmethod
    def from_slave(cls, slave) -> "EEKinematics":
        """Build from a :class:`~exoframe.kinds.slave.SlaveRobot` (its URDF, frames and joint names)."""
        from exoframe.kinematics.arm_model import ArmModel

        return cls(ArmModel.from_slave(slave))

    def bind(self, q_rad: np.ndarray, jac_out: np.ndarray, pos_out: np.ndarray):
        """A callable of no arguments that evaluates ``self(q_rad, jac_out, pos_out)`` on these arrays, checked
        once here: for a caller that owns them and calls every tick (no per-call checks or Python frame)."""
        _check_arrays(self.n, q_rad, jac_out, pos_out)
        if self._chain is None:
            return functools.partial(self, q_rad, jac_out, pos_out)
        return functools.partial(self._chain_jacobian, self._chain, q_rad, self._R_bt, self._p_b, self._kin,
                                 jac_out, pos_out)

    def __call__(self, q_rad: np.ndarray, jac_out: np.ndarray, pos_out: np.ndarray) -> None:
        """Fill ``jac_out`` (3, n), m/rad, and ``pos_out`` (3,), m, with the end-effector positional Jacobian and
        position in the base frame at ``q_rad`` (n,), rad."""
        if self._chain is not None:
            _check_arrays(self.n, q_rad, jac_out, pos_out)
            self._chain_jacobian(self._chain, q_rad, self._R_bt, self._p_b, self._kin, jac_out, pos_out)
            return
        pin = self._pin
        pin.computeJointJacobians(self.model, self.data, q_rad)
        pin.updateFramePlacement(self.model, self.data, self.fid)
        self._kernel(self._j_world, self._p_world, self._R_bt, self._p_b, jac_out, pos_out)
