"""The pybullet slave's torque-level mode: :class:`exoframe.slave_control.ImpedanceDrive` on pybullet.

What is pybullet's here is the measurement, per physics step: the joint states, the end-effector pose of the
measured joints (the arm's compiled chain), pybullet's own end-effector Jacobian (``calculateJacobian``,
rotated into the base frame) and its inverse dynamics at zero acceleration as the bias (gravity + Coriolis,
``calculateInverseDynamics``). The target, the law, its gains and limits and the start are the shared
drive's; the slave writes :attr:`~exoframe.slave_control.ImpedanceDrive.tau` with one ``TORQUE_CONTROL`` call.
"""

from __future__ import annotations

import numpy as np

from exoframe.slave_control import ImpedanceConfig, ImpedanceDrive


class PybulletImpedanceDrive(ImpedanceDrive):
    """Cartesian impedance torques for one pybullet arm (built at start, after the body is loaded).

    Args:
        p: the ``pybullet`` module; client, body: ids; joint_idx: the arm's joint indices; movable: every
            movable joint of the body in pybullet's order (the Jacobian's and inverse dynamics' columns);
        ee_link: the end-effector link index; chain_pose: the arm's :class:`exoframe.kinematics.ChainPose` in
            the base frame; base_rot_world: 3x3 rotation of the world in the base frame (``R_base^T``);
        config: the impedance gains and limits (one torque limit per arm joint); dt_s: physics step, s.

    Attributes:
        ee_link: the end-effector's pybullet link index.
    """

    def __init__(self, p, client: int, body: int, joint_idx: list[int], movable: list[int], ee_link: int,
                 chain_pose, base_rot_world: np.ndarray, config: ImpedanceConfig, dt_s: float) -> None:
        super().__init__(config, len(joint_idx), dt_s, chain_pose, plugin="pybullet slave")
        self._p, self._c, self._b = p, client, body
        self._joint_idx, self.ee_link = joint_idx, ee_link
        self._movable = movable
        self._arm_in_movable = [movable.index(j) for j in joint_idx]
        self._rot = np.ascontiguousarray(base_rot_world, dtype=float)
        self._rot_is_identity = bool(np.array_equal(self._rot, np.eye(3)))
        self._jw = np.zeros((3, len(joint_idx)))
        self._pose_measured = chain_pose.bind(self.q, self.ee_pos, self.ee_quat)
        # calculateJacobian's point is given in the link's centre-of-mass frame: the URDF link origin there
        info = p.getLinkState(body, ee_link, physicsClientId=client)
        self._local = list(p.invertTransform(info[2], info[3])[0])
        self._zeros_all = [0.0] * len(movable)

    def measure(self) -> None:
        """Joints, pose, Jacobian and bias from pybullet's current state."""
        p, c, b = self._p, self._c, self._b
        states = p.getJointStates(b, self._movable, physicsClientId=c)
        q_all = [s[0] for s in states]
        dq_all = [s[1] for s in states]
        arm = self._arm_in_movable
        q, dq = self.q, self.dq
        for k, m in enumerate(arm):
            q[k] = q_all[m]
            dq[k] = dq_all[m]
        self._pose_measured()
        lin, ang = p.calculateJacobian(b, self.ee_link, self._local, q_all, self._zeros_all, self._zeros_all,
                                       physicsClientId=c)
        jac, jw = self.jac, self._jw
        for r in range(3):
            lr, ar = lin[r], ang[r]
            for k, m in enumerate(arm):
                jac[r, k] = lr[m]
                jw[r, k] = ar[m]
        jac[3:] = jw
        if not self._rot_is_identity:
            np.matmul(self._rot, jac[:3], out=jw)
            jac[:3] = jw
            np.matmul(self._rot, jac[3:], out=jw)
            jac[3:] = jw
        bias_all = p.calculateInverseDynamics(b, q_all, dq_all, self._zeros_all, physicsClientId=c)
        for k, m in enumerate(arm):
            self.bias[k] = bias_all[m]
