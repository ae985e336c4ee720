"""The MuJoCo slave's torque-level mode: :class:`exoframe.slave_control.CartesianImpedance` on MuJoCo.

Per physics step, between ``mj_step1`` and ``mj_step2``: the measured end-effector pose (MuJoCo's kinematics
of the current joints), its Jacobian (``mj_jacBody``, linear and angular rows, rotated into the base frame),
the bias ``qfrc_bias`` (gravity + Coriolis from MuJoCo's recursive Newton-Euler) plus the stated joint
damping, one compiled impedance call, the torques into ``qfrc_applied``. The target is the commanded joints'
pose (the safety-shaped joint command, through the arm's compiled chain; once a tick), which is also the
null-space posture, and the damping acts against the commanded joint rate: the same law, gains and limits as
the pybullet slave's impedance mode.
"""

from __future__ import annotations

import numpy as np

from exoframe.exceptions import StartupError
from exoframe.slave_control import PANDA_TORQUE_RATE_MAX_NM_S, CartesianImpedance, ImpedanceConfig


def impedance_config(config: ImpedanceConfig | None, effort_max_nm: np.ndarray) -> ImpedanceConfig:
    """The profile's impedance config, with the URDF's effort limits (and the Panda's 1000 N m/s torque rate)
    when it gives none for this arm's joints (the pybullet slave's rule)."""
    cfg = config or ImpedanceConfig()
    n = len(effort_max_nm)
    update = {}
    if "torque_max_nm" not in cfg.model_fields_set:
        update["torque_max_nm"] = [float(x) for x in effort_max_nm]
    if "torque_rate_max_nm_s" not in cfg.model_fields_set:
        update["torque_rate_max_nm_s"] = [PANDA_TORQUE_RATE_MAX_NM_S[0]] * n
    return cfg.model_copy(update=update) if update else cfg


class ImpedanceDrive:
    """Cartesian impedance torques for one MuJoCo arm (built at start, after the model is compiled).

    Args:
        model, data: the arm's ``MjModel`` / ``MjData``; ee_body: the end-effector body id.
        chain_pose: the arm's :class:`exoframe.kinematics.ChainPose` in the base frame (the target's pose).
        base_R_world: 3x3 rotation of the world in the base frame (``R_base^T``); world_p_base: the base
            origin in the world (3,), m.
        damping_nm_s_rad: the model's joint damping (n,), compensated with the bias.
        config: gains and limits (one torque limit per joint); dt_s: the physics step, s.
    """

    def __init__(self, model, data, ee_body: int, chain_pose, base_R_world: np.ndarray, world_p_base: np.ndarray,
                 damping_nm_s_rad: np.ndarray, config: ImpedanceConfig, dt_s: float) -> None:
        import mujoco

        if chain_pose is None:
            raise StartupError("mujoco slave: control_mode = \"impedance\" needs an all-revolute arm chain")
        self._m, self._d, self._ee = model, data, ee_body
        n = model.nv
        self.law = CartesianImpedance(config, n, dt_s)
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
        self._jp, self._jr = np.zeros((3, n)), np.zeros((3, n))
        self._rot = np.ascontiguousarray(base_R_world, dtype=float)
        self._p_base = np.array(world_p_base, dtype=float)
        self._rot_is_identity = bool(np.array_equal(self._rot, np.eye(3)) and not self._p_base.any())
        self._v3 = np.zeros(3)
        self._damping = np.asarray(damping_nm_s_rad, dtype=float)
        self._pose_target = chain_pose.bind(self.q_target, self.target_pos, self.target_quat)
        self._qpos, self._qvel, self._qfrc_bias = data.qpos, data.qvel, data.qfrc_bias
        self._xpos, self._xquat = data.xpos[ee_body], data.xquat[ee_body]
        self._base_quat = np.zeros(4)  # world -> base rotation, w x y z
        mujoco.mju_mat2Quat(self._base_quat, self._rot.ravel())
        self._wq = np.zeros(4)
        self._jac_body, self._mul_quat = mujoco.mj_jacBody, mujoco.mju_mulQuat

    def set_target(self, q_cmd: np.ndarray, dq_cmd: np.ndarray | None = None) -> None:
        """The commanded joints (n,), rad: the target pose and the null-space posture, and their rate (n,),
        rad/s (None: at rest), once a tick."""
        self.q_target[:] = q_cmd
        if dq_cmd is None:
            self.dq_target.fill(0.0)
        else:
            self.dq_target[:] = dq_cmd
        self._pose_target()

    def start(self, q_cmd: np.ndarray) -> None:
        """Target the start joints and start the torque-rate clamp at the current bias (the arm is not dropped)."""
        self.set_target(q_cmd)
        self._measure()
        self.law.reset(self.bias)

    def _measure(self) -> None:
        m, d = self._m, self._d
        jp, jr, jac = self._jp, self._jr, self.jac
        self._jac_body(m, d, jp, jr, self._ee)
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
        np.multiply(self._damping, self._qvel, out=self.bias)
        self.bias += self._qfrc_bias

    def compute(self, out_tau_nm: np.ndarray) -> None:
        """The torques into ``out_tau_nm`` (n,), N m, at the state ``mj_step1`` just computed."""
        self._measure()
        self.status = self.law.compute(self._qpos, self._qvel, self.ee_pos, self.ee_quat, self.target_pos,
                                       self.target_quat, self.q_target, self.jac, self.bias, self.tau,
                                       self.dq_target)
        out_tau_nm[:] = self.tau
