"""A slave arm simulated in MuJoCo: Panda, KUKA iiwa or xArm from ``pybullet_data``'s URDFs, headless.

Each instance owns its ``MjModel``/``MjData``, so several coexist in one process. One tick is ``substeps``
MuJoCo steps of ``dt_s / substeps`` (:meth:`MujocoSlave.step`): the world advances only there, on the
session's clock, so sim-clock runs are deterministic. Control runs inside every physics step, between
``mj_step1`` (positions, velocities, the mass matrix and the bias forces) and ``mj_step2`` (forces,
constraints, integration).

The external wrench (F_ext of eq. 6-7) is the sum of MuJoCo's contact forces on the arm's bodies
(``mj_contactForce``: normal and friction), expressed in the base frame, moments about the end-effector: the
wrench acting on the robot, as every slave reports it. It is the mean over the tick's physics steps (the
tick's contact impulse over dt, as a force sensor averaging over its sample period): a contact resolved
within one step still shows.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field

from exoframe.exceptions import ConfigError, StartupError
from exoframe.kinds.base import PluginConfig
from exoframe.kinds.capabilities import normal_direction_into
from exoframe.kinds.scene import parse_scene
from exoframe.kinds.slave import SlaveContext, SlaveRobot, SlaveState
from exoframe.slave_control import ImpedanceConfig, impedance_config_for
from exoframe_mujoco.impedance_drive import MujocoImpedanceDrive
from exoframe_mujoco.model import (
    ContactModel,
    add_obstacles,
    arm_inverse_masses,
    build_spec,
    prepared_urdf,
    urdf_limits,
)
from exoframe_mujoco.robots import ROBOTS, urdf_path
from exoframe_mujoco.servo import clip_command_fast, servo_acceleration_fast, servo_torque_fast
from exoframe_mujoco.surface_law import SurfaceContactLaw, surface_contact_law

_F64 = np.dtype(np.float64)


class MujocoConfig(PluginConfig):
    """Configuration of the MuJoCo slave."""

    robot: Literal["panda", "kuka_iiwa", "xarm"] = Field(default="panda", description="which arm")
    control_mode: Literal["position", "impedance"] = Field(
        default="position", description="position: a joint servo, M(q) (kp e + kd de) + bias, per physics "
        "step; impedance: the shared Cartesian impedance law (exoframe.slave_control) around the commanded "
        "joints' pose, gravity and Coriolis from MuJoCo's qfrc_bias (the mode for contact work)")
    impedance: ImpedanceConfig | None = Field(
        default=None, description="impedance mode's gains and limits (default: ImpedanceConfig's Franka example "
        "gains; torque limits from the URDF's effort limits unless given)")
    substeps: int = Field(default=2, ge=1, le=50, description="MuJoCo steps per tick (timestep = dt / substeps)")
    timestep_s: float | None = Field(default=None, gt=0.0, le=0.01,
                                     description="MuJoCo timestep, s; must equal dt / substeps (None: derived)")
    integrator: Literal["implicitfast", "euler"] = Field(
        default="implicitfast", description="MuJoCo integrator (implicitfast: joint damping integrated implicitly)")
    servo_stiffness_per_s2: float = Field(
        default=1.0e4, gt=0.0, le=1.0e5, description="position servo stiffness omega^2, 1/s^2 (scaled by the "
        "mass matrix, so one value suits every arm; 1e4: a 16 Hz servo)")
    servo_damping_per_s: float = Field(default=200.0, gt=0.0, le=2000.0,
                                       description="position servo damping (2 omega = critical), 1/s")
    q_start_rad: list[float] | None = Field(default=None,
                                            description="start posture, rad (default: the robot's ready pose)")
    wrench_links: Literal["all", "hand"] = Field(
        default="all", description="contacts summed into F_ext: on any robot body, or only on the last arm "
        "link and what it carries; moments are always about the end-effector")
    gravity_m_s2: float = Field(default=9.81, ge=0.0, description="gravity magnitude, m/s^2")
    contact_timeconst_s: float | None = Field(
        default=None, gt=0.0, le=0.1, description="rigid obstacles' solref time constant, s (None: twice the "
        "timestep, MuJoCo's stiffest stable value)")
    contact_dampratio: float = Field(default=1.0, gt=0.0, le=10.0,
                                     description="rigid obstacles' solref damping ratio (1: critical)")


class MujocoSlave(SlaveRobot):
    """A MuJoCo-simulated arm, fixed base at the world origin, with optional scene obstacles."""

    Config = MujocoConfig
    reports_wrench = True

    def __init__(self, config: MujocoConfig, context: SlaveContext) -> None:
        super().__init__(config, context)
        self.spec = ROBOTS[config.robot]
        self.urdf_path = urdf_path(config.robot)
        self.ee_frame = self.spec.ee_frame
        self.base_frame = self.spec.base_frame
        self.scene = parse_scene(context.scene)
        self.substeps = config.substeps
        self.timestep_s = context.dt_s / config.substeps
        if config.timestep_s is not None and abs(config.timestep_s - self.timestep_s) > 1e-12:
            raise ConfigError(f"mujoco slave: timestep_s = {config.timestep_s} s but dt / substeps = "
                              f"{context.dt_s} / {config.substeps} = {self.timestep_s} s; set substeps = "
                              f"{context.dt_s / config.timestep_s:g} or leave timestep_s out")
        self._urdf_text, root = prepared_urdf(self.urdf_path, self.spec)
        locked = {name for name, _ in self.spec.locked}
        self.joint_names = [j.get("name") for j in root.findall("joint")
                            if j.get("type") in ("revolute", "continuous", "prismatic") and j.get("name") not in locked]
        n = len(self.joint_names)
        self.q_min_rad, self.q_max_rad, self.dq_max_rad_s, self.effort_max_nm = urdf_limits(root, self.joint_names)
        self.ddq_max_rad_s2 = np.array(self.spec.ddq_max)
        self.dddq_max_rad_s3 = np.array(self.spec.dddq_max)
        self.damping_nm_s_rad = np.array(self.spec.damping_nm_s_rad)
        if config.q_start_rad is not None and len(config.q_start_rad) != n:
            raise ConfigError(f"mujoco slave: q_start_rad has {len(config.q_start_rad)} entries; "
                              f"{config.robot} has {n} joints {self.joint_names}")
        self.q_start_rad = np.array(config.q_start_rad if config.q_start_rad is not None else self.spec.ready_rad,
                                    dtype=float)
        self.model = None
        self.data = None
        self.obstacle_geoms: list[str] = []
        self._drive: MujocoImpedanceDrive | None = None
        self._surface_law: SurfaceContactLaw | None = None
        # preallocated per-tick buffers
        self._shape = (n,)
        self._q_cmd = self.q_start_rad.copy()
        self._dq_cmd = np.zeros(n)
        self._e = np.zeros(n)
        self._tau = np.zeros(n)
        self._kp, self._kd = float(config.servo_stiffness_per_s2), float(config.servo_damping_per_s)
        self._f6 = np.zeros(6)
        self._w6 = np.zeros(6)
        self._wrench_sum = np.zeros(6)  # the tick's contact wrench, summed over its physics steps
        self._n3 = np.zeros(3)
        self._normal_sum = np.zeros(3)  # the tick's normal contact force (no friction), summed the same way
        self._quat = np.zeros(4)
        self._vec = np.zeros(3)

    # ------------------------------------------------------------------------------------------------
    def start(self) -> None:
        """Compile the arm and its scene, put the arm in its start posture."""
        import mujoco

        self._mj = mujoco
        cfg = self.config
        try:
            ms = build_spec(self._urdf_text, self.spec, self.timestep_s, cfg.integrator, cfg.gravity_m_s2)
            m = ms.compile()
        except (ValueError, RuntimeError) as err:
            raise StartupError(f"mujoco slave: MuJoCo could not compile {self.urdf_path}: {err}") from err
        names = [m.joint(i).name for i in range(m.njnt)]
        if names != self.joint_names:
            raise StartupError(f"mujoco slave: MuJoCo's joints {names} differ from the URDF's {self.joint_names}")
        d = mujoco.MjData(m)
        d.qpos[:] = self.q_start_rad
        mujoco.mj_forward(m, d)
        base = self._body_id(m, self.base_frame)
        world_R_base = d.xmat[base].reshape(3, 3).copy()
        world_p_base = d.xpos[base].copy()
        if self.scene.all_obstacles():
            contact = ContactModel(cfg.contact_timeconst_s or 2.0 * self.timestep_s, cfg.contact_dampratio)
            self.obstacle_geoms = add_obstacles(ms, self.scene, world_R_base, world_p_base, contact,
                                                arm_inverse_masses(m))
            m = ms.compile()
            d = mujoco.MjData(m)
            d.qpos[:] = self.q_start_rad
            mujoco.mj_forward(m, d)
        self._surface_law = surface_contact_law(m, self.scene.all_obstacles(), self.obstacle_geoms, self.timestep_s)
        self.model, self.data = m, d
        self._ee = self._body_id(m, self.ee_frame)
        self._base_R = world_R_base
        self._base_p = world_p_base
        self._base_is_world = bool(np.array_equal(world_R_base, np.eye(3)) and not world_p_base.any())
        self._base_quat_inv = np.zeros(4)
        mujoco.mju_mat2Quat(self._base_quat_inv, world_R_base.ravel())
        mujoco.mju_negQuat(self._base_quat_inv, self._base_quat_inv.copy())
        # which geoms' contacts make up F_ext: all the arm's, or those of the last arm link and its children
        first = 1 if cfg.wrench_links == "all" else int(m.jnt_bodyid[m.njnt - 1])
        bodies = {b for b in range(1, m.nbody) if self._in_subtree(m, b, first)}
        self._wrench_geom = np.array([int(m.geom_bodyid[g]) in bodies for g in range(m.ngeom)])
        # the views the per-tick code reads and writes (MjData owns them; made once)
        self._qpos, self._qvel = d.qpos, d.qvel
        self._qfrc_applied, self._qfrc_bias = d.qfrc_applied, d.qfrc_bias
        self._ee_xpos, self._ee_xquat = d.xpos[self._ee], d.xquat[self._ee]
        self._q_cmd[:] = self.q_start_rad
        self._dq_cmd.fill(0.0)
        self._drive = None
        if cfg.control_mode == "impedance":
            from exoframe.kinematics import ArmModel, ChainPose, chain_from_arm, chain_in_frame

            arm = ArmModel.from_slave(self)
            chain = chain_from_arm(arm)
            pose = None if chain is None else ChainPose(chain_in_frame(chain, arm.base_pose))
            # the law runs every physics step (the rate limit's step is the timestep, 1 ms by default: Franka's)
            self._drive = MujocoImpedanceDrive(m, d, self._ee, pose, world_R_base.T, world_p_base,
                                               self.damping_nm_s_rad, self.impedance_config(), self.timestep_s)
            mujoco.mj_forward(m, d)
            self._drive.start(self._q_cmd)
        self._step1, self._step2, self._mulM = mujoco.mj_step1, mujoco.mj_step2, mujoco.mj_mulM
        self._kinematics, self._contact_force = mujoco.mj_kinematics, mujoco.mj_contactForce

    def impedance_config(self) -> ImpedanceConfig:
        """The impedance mode's gains and limits: the config's, the URDF's effort limits unless it gives some
        (:func:`exoframe.slave_control.impedance_config_for`, as the pybullet slave)."""
        return impedance_config_for(self.config.impedance, self.effort_max_nm)

    @property
    def impedance_drive(self) -> MujocoImpedanceDrive | None:
        """The impedance mode's :class:`exoframe.slave_control.ImpedanceDrive` (after :meth:`start`; None in the
        position mode): its law, gains and limits and the last torques, for tests and the conformance kit."""
        return self._drive

    reports_clearance = True  # the ReportsClearance capability

    def clearance_m(self, max_m: float = 0.1) -> float:
        """The least signed distance between the arm's geoms and the scene's obstacles, m (negative: penetration
        depth), from MuJoCo's ``mj_geomDistance``; ``inf`` when none is within ``max_m`` (the
        :class:`~exoframe.kinds.ReportsClearance` capability)."""
        import mujoco

        m, d = self.model, self.data
        obs = [m.geom(name).id for name in self.obstacle_geoms]
        if not obs:
            return math.inf
        arm = [g for g in range(m.ngeom)
               if g not in obs and m.geom_bodyid[g] != 0 and (m.geom_contype[g] | m.geom_conaffinity[g])]
        best = math.inf
        for a in arm:
            for o in obs:
                dist = mujoco.mj_geomDistance(m, d, a, o, max_m, None)
                if dist < max_m:
                    best = min(best, float(dist))
        return best

    @staticmethod
    def _body_id(m, name: str) -> int:
        import mujoco

        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
        if b < 0:
            raise ConfigError(f"mujoco slave: frame {name!r} is not a body of the model; bodies: "
                              f"{sorted(m.body(i).name for i in range(m.nbody))}")
        return b

    @staticmethod
    def _in_subtree(m, b: int, root: int) -> bool:
        while b > 0:
            if b == root:
                return True
            b = int(m.body_parentid[b])
        return root == 0

    # per tick ---------------------------------------------------------------------------------------
    def command(self, q_rad: np.ndarray, dq_rad_s: np.ndarray) -> None:
        """Joint position target (clipped to the URDF limits) and velocity feed-forward (clipped to dq_max)."""
        try:
            ok = (q_rad.dtype is _F64 and q_rad.shape == self._shape and dq_rad_s.dtype is _F64
                  and dq_rad_s.shape == self._shape)
        except AttributeError:
            ok = False
        if not ok:
            raise TypeError(f"MujocoSlave.command takes float64 numpy arrays of shape {self._shape} "
                            f"(q_rad, dq_rad_s)")
        clip_command_fast(q_rad, dq_rad_s, self.q_min_rad, self.q_max_rad, self.dq_max_rad_s, self._q_cmd,
                          self._dq_cmd)
        if self._drive is not None:
            self._drive.set_target(self._q_cmd, self._dq_cmd)

    def _servo(self) -> None:
        """Joint servo: tau = M(q) kd (v - dq) + bias(q, dq) + damping dq, v = dq* + clip(kp/kd e, +-dq_max),
        clipped to the effort limits. ``kd (v - dq)`` is ``kp e + kd (dq* - dq)`` for small errors; a large
        step is approached at most at the joint speed limit instead of saturating the torques."""
        servo_acceleration_fast(self._q_cmd, self._dq_cmd, self._qpos, self._qvel, self.dq_max_rad_s, self._kp,
                                self._kd, self._e)
        self._mulM(self.model, self.data, self._tau, self._e)
        servo_torque_fast(self._tau, self._qfrc_bias, self.damping_nm_s_rad, self._qvel, self.effort_max_nm,
                          self._qfrc_applied)

    def step(self) -> None:
        """One tick: ``substeps`` MuJoCo steps, the control law inside each (and the compliant surfaces' contact
        law, :mod:`exoframe_mujoco.surface_law`)."""
        m, d, drive, law = self.model, self.data, self._drive, self._surface_law
        acc, w, accn, wn = self._wrench_sum, self._w6, self._normal_sum, self._n3
        acc.fill(0.0)
        accn.fill(0.0)
        for _ in range(self.substeps):
            self._step1(m, d)
            if law is not None and d.ncon:
                law.apply(d)
            if drive is None:
                self._servo()
            else:
                self._qfrc_applied[:] = drive.compute()
            self._step2(m, d)
            if d.ncon:  # the step's contact forces, about the end-effector where the step found it
                self._contact_wrench(w, wn)
                acc += w
                accn += wn
        if acc.any():
            acc *= 1.0 / self.substeps

    def read(self, state: SlaveState) -> None:
        """Fill joints, end-effector pose (base frame, MuJoCo's kinematics) and the contact wrench."""
        m, d = self.model, self.data
        self._kinematics(m, d)  # poses of the joints just integrated (mj_step leaves them one step behind)
        state.q_rad[:] = self._qpos
        state.dq_rad_s[:] = self._qvel
        pos, quat = state.ee_pos_m, state.ee_quat_xyzw
        if self._base_is_world:
            pos[:] = self._ee_xpos
            wxyz = self._ee_xquat
        else:
            np.subtract(self._ee_xpos, self._base_p, out=self._vec)
            np.matmul(self._vec, self._base_R, out=pos)  # R^T (x - p)
            self._mj.mju_mulQuat(self._quat, self._base_quat_inv, self._ee_xquat)
            wxyz = self._quat
        quat[0] = wxyz[1]
        quat[1] = wxyz[2]
        quat[2] = wxyz[3]
        quat[3] = wxyz[0]
        state.wrench_n[:] = self._wrench_sum
        state.fault_code = 0

    def _contact_wrench(self, out: np.ndarray, normal_out: np.ndarray) -> None:
        """Sum the contact forces on the arm (world), moments about the end-effector, into the base frame, and
        their normal parts alone (no friction: each contact's normal force along its frame's normal) into
        ``normal_out`` (3,), base frame; called after a physics step (its contacts, forces and the end-effector
        position of its ``mj_step1``)."""
        d = self.data
        ncon = d.ncon
        if ncon == 0:  # the usual tick
            out.fill(0.0)
            normal_out.fill(0.0)
            return
        contacts = d.contact
        geom, frame, cpos = contacts.geom, contacts.frame, contacts.pos
        f6, mask = self._f6, self._wrench_geom
        ex, ey, ez = self._ee_xpos
        fx = fy = fz = mx = my = mz = nx = ny = nz = 0.0
        for i in range(ncon):
            g1, g2 = geom[i]
            # MuJoCo's contact force acts on geom2 along the frame's normal (from geom1 to geom2), on geom1
            # opposite: the sign of the arm's side
            if mask[g2]:
                sign = 1.0
            elif mask[g1]:
                sign = -1.0
            else:
                continue
            self._contact_force(self.model, d, i, f6)
            fr = frame[i]
            a, b, c = sign * f6[0], sign * f6[1], sign * f6[2]
            gx = a * fr[0] + b * fr[3] + c * fr[6]
            gy = a * fr[1] + b * fr[4] + c * fr[7]
            gz = a * fr[2] + b * fr[5] + c * fr[8]
            nx += a * fr[0]
            ny += a * fr[1]
            nz += a * fr[2]
            p = cpos[i]
            rx, ry, rz = p[0] - ex, p[1] - ey, p[2] - ez
            fx += gx
            fy += gy
            fz += gz
            mx += ry * gz - rz * gy
            my += rz * gx - rx * gz
            mz += rx * gy - ry * gx
        out[0], out[1], out[2], out[3], out[4], out[5] = fx, fy, fz, mx, my, mz
        normal_out[0], normal_out[1], normal_out[2] = nx, ny, nz
        if not self._base_is_world:  # into the base frame: R^T f, R^T m
            np.matmul(out[:3], self._base_R, out=self._vec)
            out[:3] = self._vec
            np.matmul(out[3:], self._base_R, out=self._vec)
            out[3:] = self._vec
            np.matmul(normal_out, self._base_R, out=self._vec)
            normal_out[:] = self._vec

    reports_contact_normal = True  # the ReportsContactNormal capability

    def contact_normal_into(self, out: np.ndarray) -> bool:
        """The unit direction of the last tick's summed normal contact force on the arm (base frame, out of the
        surface; friction left out) into ``out`` (3,); False (``out`` untouched) without contact (the
        :class:`~exoframe.kinds.ReportsContactNormal` capability)."""
        return normal_direction_into(self._normal_sum, out)

    def hold(self) -> None:
        """Hold the current measured position with zero velocity. Never raises."""
        try:
            self._q_cmd[:] = self._qpos
            self._dq_cmd.fill(0.0)
            if self._drive is not None:
                self._drive.set_target(self._q_cmd)
        except Exception:  # noqa: BLE001 - the safe state must not raise
            pass

    def close(self) -> None:
        """Release the model and data (idempotent)."""
        self.model = None
        self.data = None
