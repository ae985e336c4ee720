"""The MuJoCo slave's torque-level mode: :class:`exoframe.slave_control.ImpedanceDrive` on MuJoCo.

What is MuJoCo's here is the measurement, per physics step between ``mj_step1`` and ``mj_step2``: the
joints (views of ``qpos``/``qvel``), the end-effector pose (MuJoCo's kinematics of the current joints), its
Jacobian (``mj_jacBody``, linear and angular rows, rotated into the base frame) and the bias ``qfrc_bias``
(gravity + Coriolis from MuJoCo's recursive Newton-Euler) plus the stated joint damping. The target, the law,
its gains and limits and the start are the shared drive's, as in the pybullet slave; the slave writes
:attr:`~exoframe.slave_control.ImpedanceDrive.tau` into ``qfrc_applied``.
"""

from __future__ import annotations

import numpy as np

from exoframe.slave_control import ImpedanceConfig, ImpedanceDrive


class MujocoImpedanceDrive(ImpedanceDrive):
    """Cartesian impedance torques for one MuJoCo arm (built at start, after the model is compiled).

    Args:
        model, data: the arm's ``MjModel`` / ``MjData``; ee_body: the end-effector body id.
        chain_pose: the arm's :class:`exoframe.kinematics.ChainPose` in the base frame (the target's pose).
        base_R_world: 3x3 rotation of the world in the base frame (``R_base^T``); world_p_base: the base
            origin in the world (3,), m.
        damping_nm_s_rad: the model's joint damping (n,), compensated with the bias.
        config: gains and limits (one torque limit per joint); dt_s: the physics step, s.

    Attributes:
        ee_body: the end-effector's body id.
    """

    def __init__(self, model, data, ee_body: int, chain_pose, base_R_world: np.ndarray, world_p_base: np.ndarray,
                 damping_nm_s_rad: np.ndarray, config: ImpedanceConfig, dt_s: float) -> None:
        import mujoco

        super().__init__(config, model.nv, dt_s, chain_pose, q_rad=data.qpos, dq_rad_s=data.qvel,
                         plugin="mujoco slave")
        self._m, self._d, self.ee_body = model, data, ee_body
        n = model.nv
        self._jp, self._jr = np.zeros((3, n)), np.zeros((3, n))
        self._rot = np.ascontiguousarray(base_R_world, dtype=float)
        self._p_base = np.array(world_p_base, dtype=float)
        self._rot_is_identity = bool(np.array_equal(self._rot, np.eye(3)) and not self._p_base.any())
        self._v3 = np.zeros(3)
        self._damping = np.asarray(damping_nm_s_rad, dtype=float)
        self._qfrc_bias = data.qfrc_bias
        self._xpos, self._xquat = data.xpos[ee_body], data.xquat[ee_body]
        self._base_quat = np.zeros(4)  # world -> base rotation, w x y z
        mujoco.mju_mat2Quat(self._base_quat, self._rot.ravel())
        self._wq = np.zeros(4)
        self._jac_body, self._mul_quat = mujoco.mj_jacBody, mujoco.mju_mulQuat

    def measure(self) -> None:
        """Pose, Jacobian and bias at the state ``mj_step1`` just computed (the joints are MuJoCo's own)."""
        m, d = self._m, self._d
        jp, jr, jac = self._jp, self._jr, self.jac
        self._jac_body(m, d, jp, jr, self.ee_body)
        if self._rot_is_identity:
            jac[:3] = jp
            jac[3:] = jr
            wxyz = self._xquat
            self.ee_pos[:] = self._xpos
        else:  # the arms here sit at the world origin with the world's axes; kept general
            np.matmul(self._rot, jp, out=jac[:3])
            np.matmul(self._rot, jr, out=jac[3:])
            self._mul_quat(self._wq, self._base_quat, self._xquat)
            wxyz = self._wq
            np.subtract(self._xpos, self._p_base, out=self._v3)
            np.matmul(self._rot, self._v3, out=self.ee_pos)
        q = self.ee_quat
        q[0], q[1], q[2], q[3] = wxyz[1], wxyz[2], wxyz[3], wxyz[0]
        np.multiply(self._damping, self.dq, out=self.bias)
        self.bias += self._qfrc_bias
