"""A slave arm simulated in pybullet: Panda, KUKA iiwa or xArm from ``pybullet_data``.

Each instance owns its own physics client (``p.connect(p.DIRECT)``), so several coexist in one process.
The time step is the session's tick period; :meth:`PybulletSlave.step` is one ``stepSimulation``.
The external wrench at the end-effector (F_ext of eq. 6-7) is the sum of pybullet's contact normal and
friction forces on the robot (all links, or only the hand with ``wrench_links = "hand"``), expressed in the
base frame, with moments about the end-effector.
"""

from __future__ import annotations

import math
import warnings
from typing import Literal

import numpy as np
from pydantic import Field

from exoframe.exceptions import ConfigError, StartupError
from exoframe.kinds.base import PluginConfig
from exoframe.kinds.capabilities import normal_direction_into
from exoframe.kinds.slave import SlaveContext, SlaveRobot, SlaveState
from exoframe.slave_control import ImpedanceConfig, impedance_config_for
from exoframe_pybullet.impedance_drive import PybulletImpedanceDrive
from exoframe_pybullet.physics_urdf import load_physics_urdf
from exoframe_pybullet.position_command import float64_vectors, position_command_fast
from exoframe_pybullet.robots import ROBOTS, urdf_path
from exoframe_pybullet.scene import box_geometry, parse_scene

#: what a Hunt-Crossley surface becomes here (pybullet's contact takes a stiffness and a damping only)
SURFACE_LAW_NOTE = ("pybullet slave: obstacle {k} ({kind}) states contact_dissipation_s_m (Hunt-Crossley alpha), which "
                    "pybullet cannot realise: its contact takes contact_stiffness_n_m and contact_damping_n_s_m only "
                    "(its solver is itself nearly inelastic: a restitution below 0.01, docs/control.md); alpha is "
                    "not applied")


class PybulletConfig(PluginConfig):
    """Configuration of the pybullet slave."""

    robot: Literal["panda", "kuka_iiwa", "xarm"] = Field(default="panda", description="which arm")
    gui: bool = Field(default=False, description="open pybullet's GUI instead of headless DIRECT mode")
    control_mode: Literal["position", "torque", "impedance"] = Field(
        default="position", description="position: pybullet's joint motors; torque: joint-space computed "
        "torque; impedance: the shared Cartesian impedance law (exoframe.slave_control) around the commanded "
        "joints' pose, gravity and Coriolis from pybullet's inverse dynamics (the mode for contact work)")
    impedance: ImpedanceConfig | None = Field(
        default=None, description="impedance mode's gains and limits (default: ImpedanceConfig's Franka example "
        "gains; torque limits from the URDF's effort limits unless given)")
    position_gain: float = Field(default=0.1, gt=0.0, le=1.0,
                                 description="pybullet motor position gain: the fraction of a position error "
                                 "closed per step (1 tracks fastest but rings on target steps)")
    velocity_gain: float = Field(default=1.0, ge=0.0, le=1.0, description="pybullet motor velocity gain")
    torque_stiffness_per_s2: float = Field(
        default=900.0, gt=0.0, le=40000.0, description="torque mode: computed-torque stiffness omega^2, 1/s^2 "
        "(scaled by the mass matrix, so one value suits every arm)")
    torque_damping_per_s: float = Field(default=60.0, ge=0.0, le=400.0,
                                        description="torque mode: computed-torque damping (2 omega = critical), 1/s")
    q_start_rad: list[float] | None = Field(default=None,
                                            description="start posture, rad (default: the robot's ready pose)")
    wrench_links: Literal["all", "hand"] = Field(
        default="all", description="contacts summed into F_ext: on any robot link, or only on the last arm "
        "link and the hand/fingers; moments are always about the end-effector")
    gravity_m_s2: float = Field(default=9.81, ge=0.0, description="gravity magnitude, m/s^2")


class PybulletSlave(SlaveRobot):
    """A pybullet-simulated arm, fixed base at the world origin, with optional scene obstacles."""

    Config = PybulletConfig
    reports_wrench = True

    def __init__(self, config: PybulletConfig, context: SlaveContext) -> None:
        super().__init__(config, context)
        self.spec = ROBOTS[config.robot]
        self.urdf_path = urdf_path(config.robot)
        self.ee_frame = self.spec.ee_frame
        self.base_frame = self.spec.base_frame
        self.scene = parse_scene(context.scene)
        self._client = -1
        self._spare = None  # (client, body) kept from _read_urdf_joints for start()
        self._body = -1
        self._obstacles: list[int] = []
        self._normal_sum = np.zeros(3)  # the last read's normal contact force, base frame (contact_normal_into)
        self._drive: PybulletImpedanceDrive | None = None
        self._read_urdf_joints()
        n = len(self.joint_names)
        if config.q_start_rad is not None and len(config.q_start_rad) != n:
            raise ConfigError(f"pybullet slave: q_start_rad has {len(config.q_start_rad)} entries; "
                             f"{config.robot} has {n} joints {self.joint_names}")
        self.q_start_rad = np.array(config.q_start_rad if config.q_start_rad is not None else self.spec.ready_rad)
        # preallocated command buffers
        self._q_cmd = self.q_start_rad.copy()
        self._shape = self._q_cmd.shape  # command()'s arrays: one value per joint
        self._dq_cmd = np.zeros(n)
        self._q = np.zeros(n)
        self._dq = np.zeros(n)
        self._tau = np.zeros(n)
        self._q_target = self._q_cmd.copy()  # what POSITION_CONTROL is given (see position_command)
        # the effort limits and gains as Python lists, for the per-tick command
        self._effort_l = self.effort_max_nm.tolist()
        self._kp_l, self._kv_l = [config.position_gain] * n, [config.velocity_gain] * n

    # ------------------------------------------------------------------------------------------------
    def _read_urdf_joints(self) -> None:
        """Joint names, limits and velocity limits from the URDF, via a pybullet client of their own.

        Headless, that client is kept, with the arm loaded as :meth:`start` loads it, for :meth:`start` to use
        (``_spare``): loading the URDF again in a new client took 0.15-0.5 s of every run's set-up. Until then
        it is private (:attr:`client_id` is -1); :meth:`close` (or the object's end) disconnects it."""
        import pybullet as p

        cid = p.connect(p.DIRECT)
        keep = False
        try:  # headless: without the visual meshes (exoframe_pybullet.physics_urdf)
            body = load_physics_urdf(p, self.urdf_path, cid, useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE)
            locked = dict(self.spec.locked)
            names, lo, hi, vmax, fmax, idx = [], [], [], [], [], []
            for j in range(p.getNumJoints(body, physicsClientId=cid)):
                info = p.getJointInfo(body, j, physicsClientId=cid)
                name = info[1].decode()
                if info[2] == p.JOINT_FIXED or name in locked:
                    continue
                names.append(name)
                idx.append(j)
                lo.append(info[8])
                hi.append(info[9])
                fmax.append(info[10])
                vmax.append(info[11])
            keep = not self.config.gui
        finally:
            if keep:
                self._spare = (cid, body)
            else:
                p.disconnect(cid)
        self.joint_names = names
        self._joint_idx = idx
        self.q_min_rad = np.array(lo)
        self.q_max_rad = np.array(hi)
        self.dq_max_rad_s = np.array(vmax)
        self.effort_max_nm = np.array(fmax)
        if self.spec.ddq_max:
            self.ddq_max_rad_s2 = np.array(self.spec.ddq_max)
            self.dddq_max_rad_s3 = np.array(self.spec.dddq_max)

    reports_clearance = True  # the ReportsClearance capability

    def clearance_m(self, max_m: float = 0.1) -> float:
        """The least signed distance between the arm and the scene's obstacles, m (negative: penetration depth),
        from pybullet's closest points (``getClosestPoints``' contact distance); ``inf`` when none is within
        ``max_m`` (the :class:`~exoframe.kinds.ReportsClearance` capability)."""
        d = math.inf
        for oid in self._obstacles:
            for cp in self._p.getClosestPoints(self._body, oid, max_m, physicsClientId=self._client):
                d = min(d, float(cp[8]))
        return d

    def obstacle_boxes(self) -> list[tuple[list[float], list[float], list[float]]]:
        """The scene's obstacles as ``(centre_m, half_extents_m, rpy_rad)`` boxes in the base frame (what a
        viewer draws: ``exoframe run --view``)."""
        return [box_geometry(ob) for ob in self.scene.all_obstacles()]

    @property
    def client_id(self) -> int:
        """This instance's pybullet physics client id (-1 before :meth:`start`)."""
        return self._client

    @property
    def body_id(self) -> int:
        """The robot's body id in this instance's client."""
        return self._body

    def start(self) -> None:
        """Connect a private physics client, load the arm in its start posture and the scene obstacles."""
        import pybullet as p

        self._p = p
        cfg = self.config
        spare, self._spare = self._spare, None
        if spare is not None:  # the client the joints were read with, the arm loaded (_read_urdf_joints)
            self._client, body = spare
        else:
            self._client = p.connect(p.GUI if cfg.gui else p.DIRECT)
        if self._client < 0:
            raise StartupError("pybullet slave: could not connect a physics client"
                               + (" (GUI needs a display; use gui = false)" if cfg.gui else ""))
        c = self._client
        p.setGravity(0.0, 0.0, -cfg.gravity_m_s2, physicsClientId=c)
        p.setTimeStep(self.context.dt_s, physicsClientId=c)
        if spare is None and cfg.gui:
            body = p.loadURDF(self.urdf_path, useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                              physicsClientId=c)
        elif spare is None:  # headless: without the visual meshes (exoframe_pybullet.physics_urdf)
            body = load_physics_urdf(p, self.urdf_path, c, useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE)
        self._body = b = body
        links = {p.getJointInfo(b, j, physicsClientId=c)[12].decode(): j
                 for j in range(p.getNumJoints(b, physicsClientId=c))}
        root = p.getBodyInfo(b, physicsClientId=c)[0].decode()
        links[root] = -1
        for frame in (self.ee_frame, self.base_frame):
            if frame not in links:
                raise ConfigError(f"pybullet slave: frame {frame!r} not in {self.urdf_path}; links: {sorted(links)}")
        self._ee_link = links[self.ee_frame]
        self._base_link = links[self.base_frame]
        # which robot links' contacts make up F_ext: all of them (a real arm's torque-based estimate also
        # attributes every contact to the end-effector), or only the last arm link and what it carries
        first = -1 if cfg.wrench_links == "all" else self._joint_idx[-1]
        self._wrench_links = frozenset(j for j in range(-1, p.getNumJoints(b, physicsClientId=c)) if j >= first)
        for j, q0 in zip(self._joint_idx, self.q_start_rad):
            p.resetJointState(b, j, q0, 0.0, physicsClientId=c)
        for j, a in zip(self._joint_idx, self.spec.armature_kg_m2):  # the motors' inertia (robots.ROBOTS)
            inertia = p.getDynamicsInfo(b, j, physicsClientId=c)[2]
            p.changeDynamics(b, j, localInertiaDiagonal=[x + a for x in inertia], physicsClientId=c)
        self._locked_idx, self._locked_q = [], []
        for name, q0 in self.spec.locked:
            j = next(j for j in range(p.getNumJoints(b, physicsClientId=c))
                     if p.getJointInfo(b, j, physicsClientId=c)[1].decode() == name)
            p.resetJointState(b, j, q0, 0.0, physicsClientId=c)
            self._locked_idx.append(j)
            self._locked_q.append(q0)
        if self._locked_idx:
            p.setJointMotorControlArray(b, self._locked_idx, p.POSITION_CONTROL, targetPositions=self._locked_q,
                                        forces=[50.0] * len(self._locked_idx), physicsClientId=c)
        # all movable joints in pybullet's order (for inverse dynamics in torque mode)
        self._movable = sorted(self._joint_idx + self._locked_idx)
        self._arm_in_movable = [self._movable.index(j) for j in self._joint_idx]
        self._zeros_all = [0.0] * len(self._movable)
        if cfg.control_mode in ("torque", "impedance"):
            # switch the default velocity motors off so applied torques act alone
            p.setJointMotorControlArray(b, self._joint_idx, p.VELOCITY_CONTROL,
                                        forces=[0.0] * len(self._joint_idx), physicsClientId=c)
            # inverse dynamics does not model joint or link damping; left in, the URDF's joint damping
            # (xArm: 1 N m s/rad on a 5e-5 kg m^2 wrist link) destabilises the computed-torque loop
            for j in range(-1, p.getNumJoints(b, physicsClientId=c)):
                p.changeDynamics(b, j, linearDamping=0.0, angularDamping=0.0, physicsClientId=c)
                if j >= 0:
                    p.changeDynamics(b, j, jointDamping=0.0, physicsClientId=c)
        self._world_T_base = self._base_pose_world()  # fixed base: read once
        self._world_T_base_inv = p.invertTransform(*self._world_T_base)
        inv_pos, inv_orn = self._world_T_base_inv
        self._base_is_world = tuple(inv_pos) == (0.0, 0.0, 0.0) and tuple(inv_orn) == (0.0, 0.0, 0.0, 1.0)
        self._ee_pose = self._measured_pose()
        self._drive = None
        if cfg.control_mode == "impedance":
            rot = np.array(p.getMatrixFromQuaternion(self._world_T_base_inv[1])).reshape(3, 3)
            self._drive = PybulletImpedanceDrive(p, c, b, self._joint_idx, self._movable, self._ee_link,
                                                 self._ee_pose, rot, self.impedance_config(), self.context.dt_s)
        self._pose_bound_to = None  # the (q, pos, quat) arrays the bound pose call reads and writes
        for ob in self.scene.all_obstacles():
            centre, half, rpy = box_geometry(ob)
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[0.6, 0.6, 0.7, 1.0],
                                      physicsClientId=c)
            pos, orn = p.multiplyTransforms(*self._world_T_base, centre, p.getQuaternionFromEuler(rpy))
            oid = p.createMultiBody(0.0, col, vis, basePosition=pos, baseOrientation=orn, physicsClientId=c)
            p.changeDynamics(oid, -1, lateralFriction=ob.lateral_friction, physicsClientId=c)
            if ob.contact_stiffness_n_m is not None:
                p.changeDynamics(oid, -1, contactStiffness=ob.contact_stiffness_n_m,
                                 contactDamping=ob.contact_damping_n_s_m or 0.0, physicsClientId=c)
            if ob.contact_dissipation_s_m is not None:
                warnings.warn(SURFACE_LAW_NOTE.format(k=len(self._obstacles), kind=ob.kind), UserWarning,
                              stacklevel=2)
            self._obstacles.append(oid)
        self._q_cmd[:] = self.q_start_rad
        self._dq_cmd.fill(0.0)
        self._apply_command()
        if self._drive is not None:
            self._drive.start(self._q_cmd)

    def impedance_config(self) -> ImpedanceConfig:
        """The impedance mode's config: the profile's, with the URDF's effort limits (and the Panda's 1000 N m/s
        torque rate) when it gives none for this arm's joints (:func:`exoframe.slave_control.impedance_config_for`)."""
        return impedance_config_for(self.config.impedance, self.effort_max_nm)

    @property
    def impedance_drive(self) -> PybulletImpedanceDrive | None:
        """The impedance mode's :class:`exoframe.slave_control.ImpedanceDrive` (after :meth:`start`; None in the
        other modes): its law, gains and limits and the last torques, for tests and the conformance kit."""
        return self._drive

    def _base_pose_world(self):
        p, c, b = self._p, self._client, self._body
        if self._base_link == -1:
            # pybullet's base pose is the base link's inertial frame; undo the inertial offset to get the
            # URDF link frame that pinocchio (and the user) call the base
            pos, orn = p.getBasePositionAndOrientation(b, physicsClientId=c)
            dyn = p.getDynamicsInfo(b, -1, physicsClientId=c)
            ipos, iorn = p.invertTransform(dyn[3], dyn[4])
            return p.multiplyTransforms(pos, orn, ipos, iorn)
        s = p.getLinkState(b, self._base_link, computeForwardKinematics=1, physicsClientId=c)
        return s[4], s[5]

    def _measured_pose(self):
        """The end-effector pose of the arm's compiled chain in the base frame
        (:class:`exoframe.kinematics.ChainPose`), read from the same URDF: the pose of the measured joints in
        one compiled pass, as a real arm's driver computes it from its encoders, instead of a
        ``getLinkState`` forward-kinematics call. None (then ``getLinkState``) for a chain that is not all
        revolute."""
        from exoframe.kinematics import ArmModel, ChainPose, chain_from_arm, chain_in_frame

        arm = ArmModel.from_slave(self)
        chain = chain_from_arm(arm)
        if chain is None:
            return None
        return ChainPose(chain_in_frame(chain, arm.base_pose))

    # per tick ---------------------------------------------------------------------------------------
    def command(self, q_rad: np.ndarray, dq_rad_s: np.ndarray) -> None:
        """Joint position target (clipped to the URDF limits) and velocity feed-forward (clipped to dq_max)."""
        if not float64_vectors(self._shape, q_rad, dq_rad_s):
            raise TypeError(f"PybulletSlave.command takes float64 numpy arrays of shape {self._shape} "
                            f"(q_rad, dq_rad_s)")
        position_command_fast(q_rad, dq_rad_s, self.q_min_rad, self.q_max_rad, self.dq_max_rad_s, self.context.dt_s,
                          self._q_cmd, self._dq_cmd, self._q_target)
        mode = self.config.control_mode
        if mode == "position":
            self._send_position()
        elif mode == "impedance":
            self._drive.set_target(self._q_cmd, self._dq_cmd)

    def _apply_command(self) -> None:
        """Send the stored command as it is (hold and start: the measured or start position, unclipped)."""
        if self.config.control_mode == "position":
            # position_command's one-step shift, without its clipping
            np.multiply(self._dq_cmd, -self.context.dt_s, out=self._q_target)
            self._q_target += self._q_cmd
            self._send_position()
        elif self._drive is not None:
            self._drive.set_target(self._q_cmd, self._dq_cmd)

    def _send_position(self) -> None:
        self._p.setJointMotorControlArray(
            self._body, self._joint_idx, self._p.POSITION_CONTROL,
            targetPositions=self._q_target.tolist(), targetVelocities=self._dq_cmd.tolist(),
            positionGains=self._kp_l, velocityGains=self._kv_l, forces=self._effort_l,
            physicsClientId=self._client)

    def _apply_torque(self) -> None:
        """Computed torque: tau = M(q) (kp e + kd de) + C(q, dq) dq + g(q) in one inverse-dynamics call,
        clipped to the URDF effort limits. Scaling the PD by M keeps light wrist links stable at dt."""
        p, cfg, c, b = self._p, self.config, self._client, self._body
        states = p.getJointStates(b, self._movable, physicsClientId=c)
        q_all = [s[0] for s in states]
        dq_all = [s[1] for s in states]
        for k, m in enumerate(self._arm_in_movable):
            self._q[k] = q_all[m]
            self._dq[k] = dq_all[m]
        # kp e + kd (dq* - dq), written as kd (v - dq) with v = dq* + clip(kp/kd e, +-dq_max): identical
        # for small errors, and a large target step is approached at most at the joint speed limit instead
        # of saturating the torques and overshooting past the joint limits
        kp, kd = cfg.torque_stiffness_per_s2, cfg.torque_damping_per_s
        np.subtract(self._q_cmd, self._q, out=self._tau)
        if kd > 0:
            self._tau *= kp / kd
            np.clip(self._tau, -self.dq_max_rad_s, self.dq_max_rad_s, out=self._tau)
            self._tau += self._dq_cmd
            self._tau -= self._dq
            self._tau *= kd
        else:
            self._tau *= kp
        acc = list(self._zeros_all)
        for k, m in enumerate(self._arm_in_movable):
            acc[m] = float(self._tau[k])
        tau_all = p.calculateInverseDynamics(b, q_all, dq_all, acc, physicsClientId=c)
        for k, m in enumerate(self._arm_in_movable):
            self._tau[k] = tau_all[m]
        np.clip(self._tau, -self.effort_max_nm, self.effort_max_nm, out=self._tau)
        p.setJointMotorControlArray(b, self._joint_idx, p.TORQUE_CONTROL, forces=self._tau.tolist(),
                                    physicsClientId=c)

    def step(self) -> None:
        """One physics step of ``dt_s``."""
        mode = self.config.control_mode
        if mode == "impedance":
            tau = self._drive.compute()
            self._p.setJointMotorControlArray(self._body, self._joint_idx, self._p.TORQUE_CONTROL,
                                              forces=tau.tolist(), physicsClientId=self._client)
        elif mode == "torque":
            self._apply_torque()
        self._p.stepSimulation(physicsClientId=self._client)

    def read(self, state: SlaveState) -> None:
        """Fill joints, end-effector pose (base frame) and the contact wrench at the end-effector."""
        p, c, b = self._p, self._client, self._body
        q, dq, _, _ = zip(*p.getJointStates(b, self._joint_idx, physicsClientId=c))
        state.q_rad[:] = q
        state.dq_rad_s[:] = dq
        if self._ee_pose is not None:
            q, pos, quat = state.q_rad, state.ee_pos_m, state.ee_quat_xyzw
            bound = self._pose_bound_to
            if bound is None or bound[0] is not q or bound[1] is not pos or bound[2] is not quat:
                # bound once per state record (checked then): the per-tick call has no checks or dispatch
                self._pose_now = self._ee_pose.bind(q, pos, quat)
                self._pose_bound_to = (q, pos, quat)
            self._pose_now()
        else:
            ls = p.getLinkState(b, self._ee_link, computeForwardKinematics=1, physicsClientId=c)
            inv_pos, inv_orn = self._world_T_base_inv
            pos, orn = p.multiplyTransforms(inv_pos, inv_orn, ls[4], ls[5])
            state.ee_pos_m[:] = pos
            state.ee_quat_xyzw[:] = orn
        self._contact_wrench(state.ee_pos_m, state.wrench_n)
        state.fault_code = 0

    def _contact_wrench(self, ee_base, out: np.ndarray) -> None:
        """Sum normal + friction contact forces on the end-effector links (world), moments about the EE
        (``ee_base``: its position in the base frame), then rotate into the base frame; the normal forces alone
        go into ``self._normal_sum`` (base frame) for :meth:`contact_normal_into`."""
        nsum = self._normal_sum
        if not self._obstacles:  # the arm is the world's only body: nothing to touch (self-contacts are
            out.fill(0.0)        # not external forces), so skip the query (~5 us a tick)
            nsum.fill(0.0)
            return
        contacts = self._p.getContactPoints(bodyA=self._body, physicsClientId=self._client)
        if not contacts:  # the usual tick
            out.fill(0.0)
            nsum.fill(0.0)
            return
        fx = fy = fz = mx = my = mz = nx = ny = nz = 0.0
        ex, ey, ez = self._to_world(ee_base)
        for cp in contacts:
            if cp[2] == self._body or cp[3] not in self._wrench_links:
                continue
            n, fn = cp[7], cp[9]
            d1, f1, d2, f2 = cp[11], cp[10], cp[13], cp[12]
            # contactNormalOnB points from B to A: the normal force on the robot (A) is +fn * n
            nx += fn * n[0]
            ny += fn * n[1]
            nz += fn * n[2]
            gx = fn * n[0] + f1 * d1[0] + f2 * d2[0]
            gy = fn * n[1] + f1 * d1[1] + f2 * d2[1]
            gz = fn * n[2] + f1 * d1[2] + f2 * d2[2]
            rx, ry, rz = cp[5][0] - ex, cp[5][1] - ey, cp[5][2] - ez
            fx += gx
            fy += gy
            fz += gz
            mx += ry * gz - rz * gy
            my += rz * gx - rx * gz
            mz += rx * gy - ry * gx
        _, inv_orn = self._world_T_base_inv
        if inv_orn == (0.0, 0.0, 0.0, 1.0):
            out[:] = (fx, fy, fz, mx, my, mz)
            nsum[:] = (nx, ny, nz)
            return
        p = self._p
        f, _ = p.multiplyTransforms((0, 0, 0), inv_orn, (fx, fy, fz), (0, 0, 0, 1))
        m, _ = p.multiplyTransforms((0, 0, 0), inv_orn, (mx, my, mz), (0, 0, 0, 1))
        nb, _ = p.multiplyTransforms((0, 0, 0), inv_orn, (nx, ny, nz), (0, 0, 0, 1))
        out[:3] = f
        out[3:] = m
        nsum[:] = nb

    reports_contact_normal = True  # the ReportsContactNormal capability

    def contact_normal_into(self, out: np.ndarray) -> bool:
        """The unit direction of the last read's summed normal contact force on the end-effector links (base
        frame, out of the surface; friction left out) into ``out`` (3,); False (``out`` untouched) without
        contact (the :class:`~exoframe.kinds.ReportsContactNormal` capability)."""
        return normal_direction_into(self._normal_sum, out)

    def _to_world(self, p_base) -> tuple:
        """A base-frame point in pybullet's world frame."""
        x, y, z = p_base.tolist()
        if self._base_is_world:
            return x, y, z
        pos, orn = self._world_T_base
        return self._p.multiplyTransforms(pos, orn, (x, y, z), (0.0, 0.0, 0.0, 1.0))[0]

    def hold(self) -> None:
        """Hold the current measured position with zero velocity. Never raises."""
        try:
            for k, s in enumerate(self._p.getJointStates(self._body, self._joint_idx, physicsClientId=self._client)):
                self._q_cmd[k] = s[0]
            self._dq_cmd.fill(0.0)
            self._apply_command()
        except Exception:  # noqa: BLE001 - the safe state must not raise
            pass

    def _drop_spare(self) -> None:
        spare, self._spare = getattr(self, "_spare", None), None
        if spare is not None:
            import pybullet as p

            p.disconnect(physicsClientId=spare[0])

    def __del__(self) -> None:
        try:
            self._drop_spare()
        except Exception:  # the interpreter's end: pybullet may be gone
            pass

    def close(self) -> None:
        """Disconnect this instance's physics client (idempotent)."""
        self._drop_spare()
        if self._client >= 0:
            try:
                self._p.disconnect(physicsClientId=self._client)
            finally:
                self._client = -1
