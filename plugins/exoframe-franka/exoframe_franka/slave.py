"""A real Franka Panda through the official ``pylibfranka`` bindings (or a simulated Panda for dry runs).

Structure: the session calls :meth:`FrankaSlave.command` at its rate (500 Hz); a 1 kHz control loop runs
:class:`~exoframe_franka.cycle.TeleopCycle` on each libfranka state and writes the torque (joint impedance)
or joint position command. With ``backend = "libfranka"`` the loop is a dedicated thread on libfranka's
active control interface and :meth:`step` is a no-op; with ``backend = "simulated"`` :meth:`step` runs the
same loop synchronously on :class:`~exoframe_franka.sim_panda.SimulatedPanda` (deterministic, no network).

The default ``control_mode = "cartesian-impedance"`` runs the shared Cartesian impedance law
(:mod:`exoframe.slave_control`, the one the pybullet slave runs) through libfranka's torque interface.

The end-effector pose is the pinocchio FK of the measured joints on the same URDF a mapping uses, so mapping
and slave agree exactly. The external wrench is libfranka's estimate ``O_F_ext_hat_K`` (base frame),
NEGATED: libfranka documents it as "Estimated external wrench (force, torque) acting on stiffness frame,
expressed relative to the base frame. Forces applied by the robot to the environment are positive, while
forces applied by the environment on the robot are negative." (``franka/robot_state.h``), whereas
``SlaveState.wrench_n`` is the wrench acting ON the robot (as pybullet's contact forces). Passed through
unchanged, force feedback would push the operator into the contact.
"""

from __future__ import annotations

import os
import threading
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from exoframe.exceptions import StartupError
from exoframe.kinds.base import PluginConfig
from exoframe.kinds.slave import SlaveContext, SlaveRobot, SlaveState
from exoframe.slave_control import ImpedanceConfig
from exoframe_franka import panda_limits as L
from exoframe_franka.cycle import CycleState, TeleopCycle

Vec7 = list[float]
Vec6 = list[float]

FAULT_CONTROL_EXCEPTION = 1
FAULT_RECOVERY_FAILED = 2


class FrankaConfig(PluginConfig):
    """Franka Panda slave configuration."""

    robot_ip: str = Field(default="172.16.0.2", description="the robot controller's address (FCI enabled)")
    backend: Literal["libfranka", "simulated"] = Field(
        default="libfranka", description="libfranka: the real robot; simulated: a simulated Panda, no network")
    control_mode: Literal["cartesian-impedance", "impedance", "position"] = Field(
        default="cartesian-impedance", description="cartesian-impedance: the shared Cartesian impedance law "
        "(exoframe.slave_control) through the torque interface; impedance: joint impedance (torque); position: "
        "libfranka joint position control")
    cartesian: ImpedanceConfig = Field(
        default_factory=ImpedanceConfig, description="cartesian-impedance gains and limits (default: Franka's "
        "example controller gains, the Panda datasheet torque and torque-rate limits)")
    stiffness_nm_per_rad: Vec7 = Field(default=[600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0],
                                       min_length=7, max_length=7, description="joint stiffness K, N m/rad")
    damping_nm_s_per_rad: Vec7 = Field(default=[50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0],
                                       min_length=7, max_length=7, description="joint damping D, N m s/rad")
    lower_torque_thresholds_nm: Vec7 = Field(default=list(L.COLLISION_LOWER_TORQUE_NM), min_length=7, max_length=7,
                                             description="collision: contact torque thresholds, N m")
    upper_torque_thresholds_nm: Vec7 = Field(default=list(L.COLLISION_UPPER_TORQUE_NM), min_length=7, max_length=7,
                                             description="collision: reflex torque thresholds, N m")
    lower_force_thresholds_n: Vec6 = Field(default=list(L.COLLISION_LOWER_WRENCH), min_length=6, max_length=6,
                                           description="collision: contact wrench thresholds, N / N m")
    upper_force_thresholds_n: Vec6 = Field(default=list(L.COLLISION_UPPER_WRENCH), min_length=6, max_length=6,
                                           description="collision: reflex wrench thresholds, N / N m (above "
                                           "exoframe's contact reflex, 60 N / 25 N m, so that one trips first)")
    bias_window_s: float = Field(default=0.5, ge=0.0, le=10.0,
                                 description="after start-up, O_F_ext_hat_K is averaged over this window with the "
                                 "robot still and unloaded and the mean taken off every later estimate, s "
                                 "(0: no bias removal)")
    bias_still_rad_s: float = Field(default=0.01, gt=0.0, le=1.0,
                                    description="the bias window is refused if any joint moves faster, rad/s")
    connect_timeout_s: float = Field(default=3.0, gt=0.0, le=60.0, description="give up connecting after, s")
    auto_recover: bool = Field(default=True, description="call automatic_error_recovery after a reflex")
    max_recoveries: int = Field(default=3, ge=0, description="recoveries per session before giving up")
    realtime: Literal["enforce", "ignore"] = Field(
        default="enforce", description="libfranka RealtimeConfig (enforce needs a PREEMPT_RT kernel)")
    limit_scale: float = Field(default=0.5, gt=0.0, le=1.0,
                               description="fraction of the datasheet velocity/acceleration/jerk limits used")
    urdf_path: str | None = Field(default=None, description="Panda URDF for kinematics (default: pybullet_data's)")
    ee_frame: str = Field(default="panda_grasptarget", description="URDF end-effector frame")

    @model_validator(mode="after")
    def _thresholds_above_the_reflex(self):
        low_t, up_t = self.lower_torque_thresholds_nm, self.upper_torque_thresholds_nm
        low_f, up_f = self.lower_force_thresholds_n, self.upper_force_thresholds_n
        if any(a > b for a, b in zip(low_t, up_t)) or any(a > b for a, b in zip(low_f, up_f)):
            raise ValueError("collision thresholds: each lower threshold must be at most its upper one")
        if min(up_f[:3]) <= L.EXOFRAME_REFLEX_FORCE_N or min(up_f[3:]) <= L.EXOFRAME_REFLEX_MOMENT_NM:
            raise ValueError(f"upper_force_thresholds_n {up_f}: the robot's own reflex must sit above exoframe's "
                             f"contact reflex ({L.EXOFRAME_REFLEX_FORCE_N:g} N, {L.EXOFRAME_REFLEX_MOMENT_NM:g} N m), "
                             "so that exoframe's trips first; allowed: forces above it, moments above it")
        return self


def estimate_wrench_bias(robot, window_s: float, still_rad_s: float, out: np.ndarray) -> dict:
    """Average ``O_F_ext_hat_K`` over ``window_s`` of ``read_once`` samples (1 kHz) with the robot still and
    unloaded; the mean goes into ``out`` (6,) and the record (window, samples, mean, standard deviation) is
    returned. A joint faster than ``still_rad_s`` during the window is a :class:`StartupError`: the robot must
    be still, or the estimate would carry its motion."""
    n = int(round(window_s / L.CYCLE_S))
    out[:] = 0.0
    if n <= 0:
        return {"window_s": 0.0, "samples": 0, "bias": [0.0] * 6, "std": [0.0] * 6}
    w = np.empty((n, 6))
    for k in range(n):
        s = robot.read_once()
        dq = np.abs(np.asarray(s.dq, float))
        if not (dq <= still_rad_s).all():
            raise StartupError(f"franka slave: the robot moved during the {window_s:g} s wrench-bias window (joint "
                               f"{int(np.argmax(dq)) + 1} at {dq.max():.3f} rad/s > {still_rad_s:g}); start it "
                               "still and unloaded, or set bias_window_s = 0")
        w[k] = s.O_F_ext_hat_K
    out[:] = w.mean(axis=0)
    return {"window_s": n * L.CYCLE_S, "samples": n, "bias": out.tolist(), "std": w.std(axis=0).tolist()}


def _default_urdf() -> str:
    try:
        import pybullet_data
    except ImportError:  # pragma: no cover - pybullet is a declared dependency
        raise StartupError("franka slave: no urdf_path given and pybullet_data (for the Panda URDF) is not "
                           "installed; set urdf_path in the slave config") from None
    return os.path.join(pybullet_data.getDataPath(), "franka_panda", "panda.urdf")


def import_pylibfranka():
    """Import ``pylibfranka`` or raise an ImportError saying how to get it."""
    try:
        import pylibfranka
    except ImportError as err:
        raise ImportError(
            "franka slave: the official 'pylibfranka' bindings are not installed "
            f"({err}). Install them on the robot PC (`pip install pylibfranka`, Ubuntu 22.04/24.04, a "
            "PREEMPT_RT kernel) or use backend = \"simulated\" for a dry run.") from None
    return pylibfranka


def connect_with_timeout(connect, address: str, timeout_s: float):
    """Run ``connect()`` (which may block) in a thread; raise TimeoutError naming ``address`` after ``timeout_s``."""
    box: dict = {}

    def run():
        try:
            box["robot"] = connect()
        except Exception as err:  # noqa: BLE001 - reported to the caller
            box["error"] = err

    t = threading.Thread(target=run, name="franka-connect", daemon=True)
    t.start()
    t.join(timeout_s)
    if t.is_alive():
        raise TimeoutError(f"franka slave: no answer from the robot at {address} within {timeout_s:g} s. Check "
                           "that the controller is on, FCI is activated in Desk, the brakes are open, and this "
                           "PC has a static address in the robot's subnet (README: network set-up).")
    if "error" in box:
        raise ConnectionError(f"franka slave: could not connect to {address}: {box['error']}") from box["error"]
    return box["robot"]


class FrankaSlave(SlaveRobot):
    """Franka Panda slave: 500 Hz targets, Ruckig-shaped 1 kHz Cartesian (or joint) impedance, external wrench."""

    Config = FrankaConfig
    reports_wrench = True

    def __init__(self, config: FrankaConfig, context: SlaveContext) -> None:
        super().__init__(config, context)
        self.joint_names = list(L.JOINT_NAMES)
        self.q_min_rad = L.Q_MIN_RAD.copy()
        self.q_max_rad = L.Q_MAX_RAD.copy()
        self.dq_max_rad_s = L.DQ_MAX_RAD_S.copy()
        self.ddq_max_rad_s2 = L.DDQ_MAX_RAD_S2.copy()
        self.dddq_max_rad_s3 = L.DDDQ_MAX_RAD_S3.copy()
        self.urdf_path = config.urdf_path or _default_urdf()
        self.ee_frame = config.ee_frame
        self.base_frame = "panda_link0"
        self.locked_joints = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}
        self.cycles_per_step = max(1, round(context.dt_s / L.CYCLE_S))
        self.cycle = None  # built in start(): the cartesian mode needs the arm model
        self._cycle_args = dict(stiffness_nm_per_rad=config.stiffness_nm_per_rad,
                                damping_nm_s_per_rad=config.damping_nm_s_per_rad, mode=config.control_mode,
                                max_target_age_s=2.0 * context.dt_s, limit_scale=config.limit_scale)
        self._lock = threading.Lock()
        self._state = CycleState()  # latest state, copied out under the lock
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._robot = None
        self._sim = None
        self._arm = None
        self.fault_code = 0
        self.recoveries = 0
        self.last_error = ""
        self._bias = np.zeros(6)  # O_F_ext_hat_K's start-up bias, N / N m (libfranka's sign)
        self.bias_record: dict | None = None
        self.collision_behavior: dict | None = None

    def start(self) -> None:
        """Connect (or create the simulated Panda), configure collision behaviour, start the 1 kHz loop."""
        from exoframe.kinematics.arm_model import ArmModel

        self._arm = ArmModel.from_slave(self)
        cfg = self.config
        cartesian = None
        if cfg.control_mode == "cartesian-impedance":
            from exoframe_franka.cartesian_torque import CartesianTorque

            cartesian = CartesianTorque(ArmModel.from_slave(self), cfg.cartesian)
        self.cycle = TeleopCycle(cartesian=cartesian, **self._cycle_args)
        if cfg.backend == "simulated":
            from exoframe_franka.sim_panda import SimulatedPanda

            self._sim = SimulatedPanda(jacobian=self._base_jacobian)
            st = self._sim.read_once()
            self._copy_state(st)
            self.cycle.reset(st.q, st.dq)
            return
        franka = import_pylibfranka()
        rt = franka.RealtimeConfig.kEnforce if cfg.realtime == "enforce" else franka.RealtimeConfig.kIgnore
        self._robot = connect_with_timeout(lambda: franka.Robot(cfg.robot_ip, rt), cfg.robot_ip,
                                           cfg.connect_timeout_s)
        robot = self._robot
        if cfg.auto_recover:
            robot.automatic_error_recovery()
        robot.set_collision_behavior(cfg.lower_torque_thresholds_nm, cfg.upper_torque_thresholds_nm,
                                     cfg.lower_force_thresholds_n, cfg.upper_force_thresholds_n)
        #: what was configured, as sent (libfranka has no read-back call; the record is the session's)
        self.collision_behavior = {"lower_torque_nm": list(cfg.lower_torque_thresholds_nm),
                                   "upper_torque_nm": list(cfg.upper_torque_thresholds_nm),
                                   "lower_wrench": list(cfg.lower_force_thresholds_n),
                                   "upper_wrench": list(cfg.upper_force_thresholds_n)}
        self.bias_record = estimate_wrench_bias(robot, cfg.bias_window_s, cfg.bias_still_rad_s, self._bias)
        s = robot.read_once()
        self._state.q[:] = s.q
        self._state.dq[:] = s.dq
        np.subtract(s.O_F_ext_hat_K, self._bias, out=self._state.wrench)
        self.cycle.reset(self._state.q, self._state.dq)
        self._thread = threading.Thread(target=self._libfranka_loop, args=(franka,), name="franka-1khz",
                                        daemon=True)
        self._thread.start()

    def _base_jacobian(self, q: np.ndarray) -> np.ndarray:
        import pinocchio as pin

        arm = self._arm
        pin.computeJointJacobians(arm.model, arm.data, q)
        pin.framesForwardKinematics(arm.model, arm.data, q)
        return pin.getFrameJacobian(arm.model, arm.data, arm.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)

    # 1 kHz loop on the real robot --------------------------------------------------------------------
    def _libfranka_loop(self, franka) -> None:
        robot, cfg = self._robot, self.config
        model = robot.load_model()
        cs = CycleState()
        while not self._stop.is_set():
            try:
                torque = cfg.control_mode != "position"
                ctrl = (robot.start_torque_control() if torque
                        else robot.start_joint_position_control(franka.ControllerMode.JointImpedance))
                while not self._stop.is_set():
                    s, _period = ctrl.readOnce()
                    cs.q[:] = s.q
                    cs.dq[:] = s.dq
                    cs.coriolis[:] = model.coriolis(s)
                    np.subtract(s.O_F_ext_hat_K, self._bias, out=cs.wrench)  # the start-up bias off
                    with self._lock:
                        self.cycle.step(cs)
                        self._copy_state(cs)
                        cmd = (franka.Torques(self.cycle.tau.tolist()) if torque
                               else franka.JointPositions(self.cycle.q_d.tolist()))
                    ctrl.writeOnce(cmd)
                break
            except Exception as err:  # noqa: BLE001 - libfranka's ControlException and network errors
                self.last_error = f"{type(err).__name__}: {err}"
                self.fault_code = FAULT_CONTROL_EXCEPTION
                if not cfg.auto_recover or self.recoveries >= cfg.max_recoveries or self._stop.is_set():
                    self.fault_code = FAULT_RECOVERY_FAILED
                    return
                self.recoveries += 1
                try:
                    robot.automatic_error_recovery()
                    s = robot.read_once()
                    with self._lock:
                        self.cycle.reset(np.asarray(s.q), np.zeros(7))  # hold where the reflex left it
                    self.fault_code = 0
                except Exception as err2:  # noqa: BLE001
                    self.last_error = f"recovery failed: {type(err2).__name__}: {err2}"
                    self.fault_code = FAULT_RECOVERY_FAILED
                    return

    def _copy_state(self, cs: CycleState) -> None:
        st = self._state
        st.q[:] = cs.q
        st.dq[:] = cs.dq
        st.wrench[:] = cs.wrench

    # per session tick --------------------------------------------------------------------------------
    def command(self, q_rad: np.ndarray, dq_rad_s: np.ndarray) -> None:
        """The latest teleop target; the 1 kHz loop shapes it with Ruckig."""
        with self._lock:
            self.cycle.set_target(q_rad, dq_rad_s)

    def step(self) -> None:
        """Simulated backend: run this tick's 1 kHz cycles. Real robot: no-op (its loop runs on its own)."""
        sim = self._sim
        if sim is None:
            return
        impedance = self.config.control_mode != "position"
        for _ in range(self.cycles_per_step):
            st = sim.read_once()
            self.cycle.step(st)
            if impedance:
                sim.write_once(tau_nm=self.cycle.tau)
            else:
                sim.write_once(q_d_rad=self.cycle.q_d)
        self._copy_state(sim.read_once())

    def read(self, state: SlaveState) -> None:
        """Latest joints, FK end-effector pose (base frame) and the external wrench ON the robot (libfranka's
        O_F_ext_hat_K negated: see the module docstring)."""
        import pinocchio as pin

        with self._lock:
            state.q_rad[:] = self._state.q
            state.dq_rad_s[:] = self._state.dq
            np.negative(self._state.wrench, out=state.wrench_n)
        arm = self._arm
        pin.framesForwardKinematics(arm.model, arm.data, state.q_rad)
        m = arm.base_pose.actInv(arm.data.oMf[arm.ee_frame_id])
        state.ee_pos_m[:] = m.translation
        state.ee_quat_xyzw[:] = pin.Quaternion(m.rotation).coeffs()
        state.fault_code = self.fault_code

    def hold(self) -> None:
        """Hold the measured position (target = current joints, zero velocity). Never raises."""
        try:
            with self._lock:
                self.cycle.hold_at(self._state.q)
        except Exception:  # noqa: BLE001
            pass

    def close(self) -> None:
        """Stop the 1 kHz loop and release the robot (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            self._thread = None
        if self._robot is not None:
            try:
                self._robot.stop()
            except Exception:  # noqa: BLE001
                pass
            self._robot = None
