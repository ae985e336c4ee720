"""The pybullet slave's torque-level mode: :class:`exoframe.slave_control.CartesianImpedance` on pybullet.

Per physics step: the joint states, the end-effector pose of the measured joints and of the commanded joints
(the target: the safety-shaped joint command, through the arm's compiled chain), pybullet's own end-effector
Jacobian (``calculateJacobian``, rotated into the base frame) and its inverse dynamics at zero acceleration
as the bias (gravity + Coriolis, ``calculateInverseDynamics``), then one compiled impedance call and one
``TORQUE_CONTROL`` write. The commanded joints are also the null-space posture, and their rate the target
velocity the damping acts against.
"""

from __future__ import annotations

import numpy as np

from exoframe.exceptions import StartupError
from exoframe.slave_control import CartesianImpedance, ImpedanceConfig


class ImpedanceDrive:
    """Cartesian impedance torques for one pybullet arm (built at start, after the body is loaded).

    Args:
        p: the ``pybullet`` module; client, body: ids; joint_idx: the arm's joint indices; movable: every
            movable joint of the body in pybullet's order (the Jacobian's and inverse dynamics' columns);
        ee_link: the end-effector link index; chain_pose: the arm's :class:`exoframe.kinematics.ChainPose` in
            the base frame; base_rot_world: 3x3 rotation of the world in the base frame (``R_base^T``);
        config: the impedance gains and limits (one torque limit per arm joint); dt_s: physics step, s.
    """

    def __init__(self, p, client: int, body: int, joint_idx: list[int], movable: list[int], ee_link: int,
                 chain_pose, base_rot_world: np.ndarray, config: ImpedanceConfig, dt_s: float) -> None:
        if chain_pose is None:
            raise StartupError("pybullet slave: control_mode = \"impedance\" needs an all-revolute arm chain "
                               "(its end-effector pose from the compiled chain)")
        self._p, self._c, self._b = p, client, body
        self._joint_idx, self._ee_link = joint_idx, ee_link
        self._movable = movable
        self._arm_in_movable = [movable.index(j) for j in joint_idx]
        n = len(joint_idx)
        self.law = CartesianImpedance(config, n, dt_s)
        self.q = np.zeros(n)
        self.dq = np.zeros(n)
        self.q_target = np.zeros(n)
        self.ee_pos = np.zeros(3)
        self.ee_quat = np.array([0.0, 0.0, 0.0, 1.0])
        self.target_pos = np.zeros(3)
        self.target_quat = np.array([0.0, 0.0, 0.0, 1.0])
        self.jac = np.zeros((6, n))
        self.bias = np.zeros(n)
        self.tau = np.zeros(n)
        self.status = 0
        self._rot = np.ascontiguousarray(base_rot_world, dtype=float)
        self._rot_is_identity = bool(np.array_equal(self._rot, np.eye(3)))
        self._jw = np.zeros((3, n))
        self._pose_measured = chain_pose.bind(self.q, self.ee_pos, self.ee_quat)
        self._pose_target = chain_pose.bind(self.q_target, self.target_pos, self.target_quat)
        # calculateJacobian's point is given in the link's centre-of-mass frame: the URDF link origin there
        info = p.getLinkState(body, ee_link, physicsClientId=client)
        self._local = list(p.invertTransform(info[2], info[3])[0])
        self._zeros_all = [0.0] * len(movable)

    def start(self, q_cmd: np.ndarray) -> None:
        """Start the torque-rate clamp at the bias of the current state (the arm is not dropped)."""
        self.compute(q_cmd)  # fills bias; the clamp then starts from it
        self.law.reset(self.bias)

    def compute(self, q_cmd: np.ndarray, dq_cmd: np.ndarray | None = None) -> np.ndarray:
        """The torques (n,), N m, for the commanded joints ``q_cmd`` (n,), rad, and their rate ``dq_cmd`` (n,),
        rad/s (the damping acts on the velocity error against it; None: zero), at the current physics state."""
        p, c, b = self._p, self._c, self._b
        states = p.getJointStates(b, self._movable, physicsClientId=c)
        q_all = [s[0] for s in states]
        dq_all = [s[1] for s in states]
        arm = self._arm_in_movable
        q, dq = self.q, self.dq
        for k, m in enumerate(arm):
            q[k] = q_all[m]
            dq[k] = dq_all[m]
        self.q_target[:] = q_cmd
        self._pose_measured()
        self._pose_target()
        lin, ang = p.calculateJacobian(b, self._ee_link, self._local, q_all, self._zeros_all, self._zeros_all,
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
        self.status = self.law.compute(q, dq, self.ee_pos, self.ee_quat, self.target_pos, self.target_quat,
                                       self.q_target, jac, self.bias, self.tau, dq_cmd)
        return self.tau
