"""A protocol-faithful simulator of the AIMech's motors (and its arm-length ADC node) on python-can buses.

Each simulated motor answers the frames of ``shared/reference/can-protocols.md`` exactly as described there:
every request gets its reply, enable/disable (DAMIAO) and reset/run mode (RobStride), latched faults and their
clearing, DAMIAO registers (PMAX/VMAX/TMAX, TIMEOUT, ids, ...) and RobStride parameters, set-zero, set-id, save,
and the motor's own CAN timeout (wall-clock time, as on the hardware).

Dynamics are the exoskeleton's own, coupled: all joints advance together by one session tick ``dt_s`` once
every motor driven in the previous tick has received this tick's motion command (so a faster-than-real-time
sim-clock session and a real-time one see the same physics), by the forward dynamics of the exo model the
master uses (``exoframe.exo.model.ExoModel``: the articulated-body algorithm on its pinocchio model, the full
M(q), Coriolis and gravity coupling; compiled with the rest of the tick in
:mod:`exoframe_aimech.coupled_dynamics`, held to ``pin.aba`` by the tests)::

    (M(q) + diag(J_rotor)) ddq + C(q, dq) dq + G(q) = tau_motor + tau_operator - b dq - c sign(dq)

with J_rotor the reflected rotor inertia (pinocchio's armature), the motor's MIT law
T = kp (p_des - p) + kd (v_des - v) + t_ff saturated at its peak torque, Coulomb friction applied implicitly per
joint (sticks when it can), mechanical end stops 3 degrees beyond the joint range, and a first-order thermal
model (rise ~ T^2, decay to 25 degC) that trips the over-temperature fault. The operator's arm is the load: a
joint-space spring-damper pulling toward the demo's figure-eight posture (when a simulated wearer is set), so a
torque error at one joint shows in the others as it would on the device.

**The instant a reply reports.** A real motor answers a command at once with its current measurement; so does
this one: the reply to tick k's motion command carries the state when the command arrived, which is the state
at tick k's instant (the end of tick k-1's step), and the torque the motor was producing then; tick k's step
then applies the command. The driver, which reads tick k's replies at tick k+1, so reads the state one period
old (on hardware: the period less the time to the tick's write and the motors' ~0.2 ms response; the older
simulator answered after the step, a reading of age zero that no device gives). The replies of a tick are
built as the commands come and sent back to back once the tick's batch is complete (one burst per bus on a bus
that carries bursts), so every joint's reply reports the same instant; in the simulator's own process they go
out before the step, which then runs while the driver reads (the step is out of the driver's wait). A batch
that stays incomplete (a motor that stopped hearing, a tool driving one motor) is stepped after
:data:`BATCH_WAIT_S` of wall time, or when a motor's next command arrives.

Fault injection (:meth:`MotorSimulator.inject`): ``over_temperature``, ``over_current``, ``comm_loss`` (the
motor neither hears nor answers; its own CAN timeout then fires), ``silent`` (acts on commands, never
answers), ``corrupt`` (next replies arrive with a wrong DLC), ``error_frame`` (next replies go out as CAN error
frames with the reply's id and ``data``, default the reply's first byte then all ones: a controller's error
report that a careless decoder takes for a reply at +PMAX / +VMAX / +TMAX),
``restore`` (end comm_loss / silent / corrupt / error_frame); :meth:`MotorSimulator.heat` sets a motor's
temperature without tripping its own protection (what the host's temperature check is for).
"""

from __future__ import annotations

import math
import random
import select
import threading
import time

import can
import numpy as np

from exoframe.exceptions import ConfigError
from exoframe_aimech import arm_length_frame as alf
from exoframe_aimech import coupled_dynamics as cd
from exoframe_aimech import damiao_protocol as dm
from exoframe_aimech import robstride_protocol as rs
from exoframe_aimech.config import MOTOR_PROTOCOL, AimechConfig, JointConfig
from exoframe_aimech.loopback_bus import MAX_BURST

#: physical peak torque of each model, N m (datasheets; geometry.MOTOR_PEAK_NM)
PEAK_NM = {"RS03": 60.0, "DM4340": 28.0, "DM4310": 10.0}
#: the limits the simulated DAMIAO motors hold in registers 21-23 (DM4340: one of the disagreeing defaults)
SIM_DAMIAO_LIMITS = {"DM4310": (12.5, 30.0, 10.0), "DM4340": (12.5, 10.0, 28.0)}
#: reflected rotor inertia at the output, kg m^2
ROTOR_INERTIA = {"RS03": 0.02, "DM4340": 0.004, "DM4310": 0.0015}
VISCOUS = {"RS03": 0.08, "DM4340": 0.04, "DM4310": 0.01}           # N m s/rad
COULOMB = {"RS03": 0.25, "DM4340": 0.12, "DM4310": 0.03}           # N m
#: heating coefficient K/s per (N m)^2: ~60 K steady rise at the rated torque with a 600 s time constant
HEAT = {"RS03": 60.0 / (20.0 ** 2 * 600.0), "DM4340": 60.0 / (9.0 ** 2 * 600.0), "DM4310": 60.0 / (3.0 ** 2 * 600.0)}
THERMAL_TAU_S = 600.0
AMBIENT_C = 25.0
OVER_TEMP_C = 100.0
END_STOP_MARGIN_RAD = math.radians(3.0)
#: the longest a tick's batch of motion commands waits for a motor that stopped hearing, s (wall time; the
#: batch then learns to do without it)
BATCH_WAIT_S = 0.02
#: integration substeps per tick (semi-implicit Euler)
SUBSTEPS = 4
FAULT_KINDS = ("over_temperature", "over_current", "comm_loss", "silent", "corrupt", "error_frame", "error_burst",
               "bus_off", "restore")
#: SocketCAN's bus-off error class in an error frame's id (linux/can/error.h)
CAN_ERR_BUSOFF = 0x00000040


def _has_fileno(bus) -> bool:
    try:
        bus.fileno()
    except (NotImplementedError, OSError, AttributeError):
        return False
    return True


class SimMotor:
    """One simulated motor and the joint it drives."""

    def __init__(self, index: int, joint: JointConfig, inertia: float, uid: int) -> None:
        self.index = index
        self.joint = joint
        self.model = joint.motor
        self.protocol = MOTOR_PROTOCOL[joint.motor]
        self.bus = joint.bus
        self.can_id = joint.can_id
        self.host_id = joint.host_id            # RobStride: host to answer; DAMIAO: MST_ID
        self.uid = uid
        self.inertia = inertia
        self.viscous = VISCOUS[self.model]
        self.coulomb = COULOMB[self.model]
        self.peak = PEAK_NM[self.model]
        # state (joint space)
        self.q = 0.5 * (joint.q_min_rad + joint.q_max_rad)
        self.dq = 0.0
        self.tau_motor = 0.0
        self.temp_c = AMBIENT_C
        self.zero_shift = 0.0                   # motor-frame angle subtracted by set-zero
        self.t_sim = 0.0
        self.enabled = False
        self.disable_commands = 0               # disable (DAMIAO) / stop (RobStride) requests received
        self.enable_commands = 0                # enable requests received
        self.fault = 0                          # DAMIAO ERR code or RobStride fault bits; 0 = healthy
        self.last_rx = time.monotonic()
        self.cmd = (0.0, 0.0, 0.0, 0.0, 0.0)    # p_des, v_des, kp, kd, t_ff (motor frame)
        self.silent = False
        self.comm_loss = False
        self.corrupt_n = 0
        self.error_frame_n = 0
        self.error_frame_data: bytes | None = None
        self.error_burst_n = 0                  # error frames still to send, one after each reply
        self.bus_off = False                    # its bus went off: nothing it sends arrives
        self.trip_c = OVER_TEMP_C               # the motor's own over-temperature trip, deg C
        self.flash_writes = 0
        self.operator_k = 0.0
        self.operator_d = 0.0
        if self.protocol == "damiao":
            pmax, vmax, tmax = SIM_DAMIAO_LIMITS[self.model]
            self.regs: dict[int, float | int] = {
                0: 10.0, 1: 0.0, 2: OVER_TEMP_C, 3: 0.9 * self.peak, 4: 10.0, 5: -10.0, 6: vmax,
                dm.RID_MST_ID: self.host_id, dm.RID_CAN_ID: self.can_id, dm.RID_TIMEOUT: 0,
                dm.RID_CTRL_MODE: 1, 11: 0.0, 12: 0.0, dm.RID_HW_VER: 3, dm.RID_SW_VER: 5014,
                dm.RID_SN: uid & 0xFFFFFFFF, 16: 14, dm.RID_PMAX: pmax, dm.RID_VMAX: vmax, dm.RID_TMAX: tmax,
                dm.RID_CAN_BAUD: 4, 36: 1,
            }
        else:
            self.params: dict[int, float | int] = {
                rs.P_RUN_MODE: 0, rs.P_IQ_REF: 0.0, rs.P_SPD_REF: 0.0, rs.P_LIMIT_TORQUE: self.peak,
                rs.P_LOC_REF: 0.0, rs.P_LIMIT_SPD: 20.0, rs.P_LIMIT_CUR: 43.0, rs.P_LOC_KP: 30.0,
                rs.P_CAN_TIMEOUT: 0, rs.P_VBUS: 48.0,
            }
            self.rs_mode = rs.MODE_RESET
            self.rs_limits = rs.RS03_LIMITS

    # --- joint <-> motor frame ----------------------------------------------------------------------
    def motor_q(self) -> float:
        """Motor angle, rad: the joint angle through direction, gear and zero offset, less any zero shift."""
        j = self.joint
        return j.direction * j.gear * (self.q - j.zero_offset_rad) - self.zero_shift

    def motor_dq(self) -> float:
        """Motor speed, rad/s: the joint speed through direction and gear."""
        return self.joint.direction * self.joint.gear * self.dq

    def damiao_limits(self) -> tuple[float, float, float]:
        """The DAMIAO's scaling limits from its registers (PMAX rad, VMAX rad/s, TMAX N m)."""
        return float(self.regs[dm.RID_PMAX]), float(self.regs[dm.RID_VMAX]), float(self.regs[dm.RID_TMAX])

    def timeout_s(self) -> float:
        """The motor's CAN timeout, s, from its DAMIAO register or RobStride parameter."""
        if self.protocol == "damiao":
            return int(self.regs[dm.RID_TIMEOUT]) * dm.TIMEOUT_UNIT_S
        return int(self.params[rs.P_CAN_TIMEOUT]) * rs.CAN_TIMEOUT_UNIT_S

    @property
    def active(self) -> bool:
        """Enabled and producing torque."""
        if self.protocol == "damiao":
            return self.enabled and self.fault == 0
        return self.rs_mode == rs.MODE_RUN and self.fault == 0

    def latch(self, code: int) -> None:
        """Latch a fault (DAMIAO ERR code / RobStride fault bit mask) and drop out of enable."""
        self.fault = code if self.protocol == "damiao" else (self.fault | code)
        self.enabled = False
        if self.protocol == "robstride":
            self.rs_mode = rs.MODE_RESET
        self.tau_motor = 0.0

    # --- dynamics -------------------------------------------------------------------------------------
    def step(self, dt: float, gravity_nm: float, operator_nm: float, substeps: int = 4) -> None:
        """Advance the joint by ``dt`` under the current command, gravity and the wearer's torque."""
        j = self.joint
        sign = j.direction * j.gear
        h = dt / substeps
        p_des, v_des, kp, kd, t_ff = self.cmd
        active = self.active
        for _ in range(substeps):
            if active:
                t = kp * (p_des - self.motor_q()) + kd * (v_des - self.motor_dq()) + t_ff
                t = min(self.peak, max(-self.peak, t))
            else:
                t = 0.0
            self.tau_motor = t
            f = sign * t + operator_nm - gravity_nm - self.viscous * self.dq
            v = self.dq + h * f / self.inertia
            imp = h * self.coulomb / self.inertia
            v = 0.0 if abs(v) <= imp else v - math.copysign(imp, v)
            q = self.q + h * v
            lo, hi = j.q_min_rad - END_STOP_MARGIN_RAD, j.q_max_rad + END_STOP_MARGIN_RAD
            if q < lo:
                q, v = lo, max(v, 0.0)
            elif q > hi:
                q, v = hi, min(v, 0.0)
            self.q, self.dq = q, v
            self.temp_c += h * (HEAT[self.model] * t * t - (self.temp_c - AMBIENT_C) / THERMAL_TAU_S)
        self.t_sim += dt
        if self.temp_c > self.trip_c and self.fault == 0:
            self.latch(0xC if self.protocol == "damiao" else 1 << 2)

    def mos_temp_c(self) -> float:
        """Driver MOSFET temperature, deg C, modelled as 60 % of the motor's temperature rise above ambient."""
        return AMBIENT_C + 0.6 * (self.temp_c - AMBIENT_C)


class MotorSimulator:
    """All the AIMech's motors (and the ADC node) on python-can buses, one service thread per bus.

    Args:
        config: the master's :class:`AimechConfig` (buses, joints); every bus must be ``virtual``.
        dt_s: physics advanced per motion command, s (the session's tick).
        upper_arm_mm, forearm_mm: the wearer's true arm lengths (ADC voltages and the gravity model).
        fits: ((slope_mm_per_v, intercept_mm) upper, (..) forearm): the rheostats' true calibration.
        absent: joint names whose motor is not on the bus; extra: (bus, model, can_id) of unexpected motors.
        initial_q_rad: start posture (7,), default the exo model's home posture.
        device: the as-built arm (:class:`exoframe.exo.as_built.AsBuiltDevice`): its masses, centres of mass
            and friction are what the simulator integrates; None: the nominal model and the motor tables.
    """

    def __init__(self, config: AimechConfig, dt_s: float = 0.002, upper_arm_mm: float = 339.0,
                 forearm_mm: float = 256.0, fits=((20.0, 280.0), (16.0, 220.0)), absent=(), extra=(),
                 initial_q_rad=None, device=None) -> None:
        self.config = config
        self.dt_s = float(dt_s)
        scfg = config.simulator
        self.device = device
        self.rng = random.Random(scfg.seed)
        self.exo = None
        self.intent = None
        try:
            from exoframe.exo.model import ExoModel

            self.exo = ExoModel(upper_arm_mm, forearm_mm,
                                inertias=device.inertias() if device is not None else None)
        except ImportError:  # model not installed: per-joint constants, no gravity
            pass
        home = np.array(initial_q_rad if initial_q_rad is not None else
                        (self.exo.home_q_rad if self.exo is not None else
                         [0.5 * (j.q_min_rad + j.q_max_rad) for j in config.joints]), dtype=float)
        m_diag = np.diag(self.exo.mass_matrix(home)) if self.exo is not None else np.full(7, 0.05)
        self.motors: list[SimMotor] = []
        for i, j in enumerate(config.joints):
            if j.name in absent:
                continue
            m = SimMotor(i, j, float(m_diag[i]) + ROTOR_INERTIA[j.motor] * j.gear ** 2,
                         self.rng.getrandbits(64))
            m.q = float(home[i])
            if device is not None:  # the as-built joint's own friction
                m.coulomb, m.viscous = float(device.coulomb_nm[i]), float(device.viscous_nm_s[i])
            self.motors.append(m)
        for bus, model, cid in extra:
            proto = MOTOR_PROTOCOL[model]
            fake = JointConfig(name=f"extra-{bus}-{cid}", motor=model, bus=bus, can_id=cid,
                               host_id=0xFD if proto == "robstride" else cid + 0x10, q_min_rad=-3.0, q_max_rad=3.0)
            self.motors.append(SimMotor(-1, fake, 0.05, self.rng.getrandbits(64)))
        self.by_index = {m.index: m for m in self.motors if m.index >= 0}
        # coupled dynamics: the exo model's ABA with the rotors' reflected inertia as armature
        self._coupled = self.exo is not None
        self._batch: set[int] = set()         # joints commanded since the last step
        self._expected: set[int] = set(self.by_index)  # joints the driver commanded in the last step
        # (bus, id, extended, data, error) replies built as their commands came, sent back to back when the
        # tick's batch is complete: one burst per bus (as a CAN adapter hands its host the frames it received
        # since the last read), not spread over the time this interpreter takes to handle each command
        self._held: list = []
        self._sockets = False
        self._batch_t0 = 0.0
        self._ddq = np.zeros(7)
        self._qv = home.copy()
        self._dqv = np.zeros(7)
        # per-joint constants of the coupled step (joints without a motor stay put)
        self._joint_motors = [self.by_index[i] for i in sorted(self.by_index)]
        self._cmd = np.zeros((5, 7))
        self._on, self._zshift, self._temp, self._t_motor = np.zeros(7), np.zeros(7), np.full(7, AMBIENT_C), np.zeros(7)
        # the compiled tick's per-joint constants, one table (coupled_dynamics.PAR_ROWS rows); the named
        # attributes are its rows (views: a write to one is what the tick reads)
        par = self._par = np.zeros((cd.PAR_ROWS, 7))
        self._moving, self._visc = par[cd.MOVING], par[cd.VISCOUS]
        self._sign, self._zoff, self._peak = par[cd.SIGN], par[cd.ZERO_OFFSET], par[cd.PEAK]
        self._heat, self._coulomb_per_j = par[cd.HEAT], par[cd.COULOMB_PER_INERTIA]
        self._lo, self._hi = par[cd.LOW], par[cd.HIGH]
        self._coulomb_nm = par[cd.COULOMB]  # sliding Coulomb friction, N m (the stuck joint's: _coulomb_per_j)
        self._sign[:] = 1.0
        self._lo[:], self._hi[:] = -np.inf, np.inf
        self._tau_work = np.zeros(7)
        for i, j in enumerate(config.joints):
            self._sign[i], self._zoff[i] = j.direction * j.gear, j.zero_offset_rad
            self._lo[i], self._hi[i] = j.q_min_rad - END_STOP_MARGIN_RAD, j.q_max_rad + END_STOP_MARGIN_RAD
        for m in self._joint_motors:
            i = m.index
            self._moving[i] = 1.0
            self._peak[i], self._visc[i], self._heat[i] = m.peak, m.viscous, HEAT[m.model]
            self._coulomb_per_j[i] = m.coulomb / m.inertia
            self._coulomb_nm[i] = m.coulomb
        if self._coupled:
            arm = np.zeros(7)
            for i, j in enumerate(config.joints):
                arm[i] = ROTOR_INERTIA[j.motor] * j.gear ** 2
            self.exo.model.armature = arm
            if not scfg.gravity:
                self.exo.model.gravity.linear = np.zeros(3)
            self._chain = cd.chain_tables(self.exo.model)  # the compiled ABA's copy of the model
            self._aba_work = cd.aba_work(7)
        self.q_all = home.copy()
        self.gravity_all = np.zeros(7)
        self.operator_all = np.zeros(7)
        self._q_int = home.copy()
        self._q_int_prev = home.copy()
        self._dq_int = np.zeros(7)
        self._pos = np.zeros(3)
        self._vel = np.zeros(3)
        self._t_cached = -1.0
        self.path = None
        self._op_k, self._op_d = par[cd.OP_K], par[cd.OP_D]
        if scfg.operator == "figure_eight" and self.exo is not None:
            from exoframe.exo.figure_eight import FigureEight

            self.exo.update(home)
            self.path = FigureEight(self.exo.ee_pos_m.copy(), scfg.width_m, scfg.freq_hz, "yz", 1.0)
            for m in self.motors:
                if m.index >= 0:
                    m.operator_k = scfg.operator_stiffness_nm_rad[m.index]
                    m.operator_d = 1.4 * math.sqrt(m.operator_k * m.inertia)
                    self._op_k[m.index], self._op_d[m.index] = m.operator_k, m.operator_d
        self.fits = fits
        self.upper_arm_mm = upper_arm_mm
        self.forearm_mm = forearm_mm
        self.estop_pressed = False
        self.adc_fault = False
        self.adc_silent = False
        self._adc_counter = 0
        self._adc_next_t = 0.0
        self._adc_next_wall = 0.0
        self.lock = threading.RLock()
        self._buses: dict[str, can.BusABC] = {}
        self._threads: list[threading.Thread] = []
        self._stop = threading.Event()
        self.frames_in = 0
        self.frames_out = 0
        self._outbox: list | None = None  # (bus, id, extended, data, error) held while replies are built
        #: time spent answering frames and stepping the physics (the simulator's own cost), ns: wall time
        #: (``busy_ns``, which includes any time the OS gave the core to another process meanwhile) and the
        #: service threads' CPU time (``busy_cpu_ns``)
        self.busy_ns = 0
        self.busy_cpu_ns = 0
        self.steps = 0    # coupled dynamics steps

    # --- lifecycle ----------------------------------------------------------------------------------
    def start(self, buses: dict | None = None) -> "MotorSimulator":
        """Open one virtual bus per configured bus (or serve ``buses``, {name: python-can bus}) and answer."""
        for b in self.config.buses:
            if buses is not None:
                self._buses[b.name] = buses[b.name]
                continue
            if b.interface != "virtual":
                raise ConfigError(f"the simulator only runs on python-can's 'virtual' interface; bus {b.name} "
                                 f"is {b.interface!r}")
            self._buses[b.name] = can.Bus(interface="virtual", channel=b.channel, receive_own_messages=False)
        self._sockets = all(_has_fileno(bus) for bus in self._buses.values())
        if self._sockets:
            # sockets (the loopback buses of the simulator's own process): one thread waits on all of them, so
            # a tick's frames from both buses are answered without two threads handing the interpreter over
            self._threads.append(threading.Thread(target=self._serve_all, name="aimech-sim", daemon=True))
        else:  # python-can's virtual bus (a queue per bus): one thread per bus
            for name, bus in self._buses.items():
                self._threads.append(threading.Thread(target=self._serve, args=(name, bus),
                                                      name=f"aimech-sim-{name}", daemon=True))
        for t in self._threads:
            t.start()
        return self

    def close(self) -> None:
        """Stop the service threads and release the buses."""
        self._stop.set()
        for t in self._threads:
            t.join(timeout=1.0)
        self._threads.clear()
        for bus in self._buses.values():
            bus.shutdown()
        self._buses.clear()

    def __enter__(self) -> "MotorSimulator":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    # --- test / scenario controls -------------------------------------------------------------------
    def motor(self, joint: int | str) -> SimMotor:
        """The simulated motor of a joint index or name."""
        for m in self.motors:
            if m.index == joint or m.joint.name == joint:
                return m
        raise KeyError(f"no simulated motor for joint {joint!r}")

    def inject(self, joint: int | str, kind: str, count: int = 1, data: bytes | None = None) -> None:
        """Inject a fault into one motor; ``kind`` one of :data:`FAULT_KINDS` (``data``: an error frame's body)."""
        m = self.motor(joint)
        with self.lock:
            if kind == "over_temperature":
                m.temp_c = OVER_TEMP_C + 5.0
                m.latch(0xC if m.protocol == "damiao" else 1 << 2)
                self._report_fault(m)
            elif kind == "over_current":
                m.latch(0xA if m.protocol == "damiao" else 1 << 1)
                self._report_fault(m)
            elif kind == "comm_loss":
                m.comm_loss = True
            elif kind == "silent":
                m.silent = True
            elif kind == "corrupt":
                m.corrupt_n = count
            elif kind == "error_frame":
                m.error_frame_n = count
                m.error_frame_data = None if data is None else bytes(data)
            elif kind == "error_burst":  # the reply still arrives, followed by an error frame (a noisy bus)
                m.error_burst_n = count
            elif kind == "bus_off":  # its bus's controller goes bus-off: one report, then every motor on it silent
                m.error_burst_n = 0
                m.bus_off_report = True
                for other in self.motors:
                    if other.bus == m.bus:
                        other.bus_off = True
            elif kind == "restore":
                m.comm_loss = m.silent = False
                m.corrupt_n = m.error_frame_n = m.error_burst_n = 0
            else:
                raise ValueError(f"unknown fault kind {kind!r}; allowed: {', '.join(FAULT_KINDS)}")

    def heat(self, joint: int | str, temp_c: float, trip_c: float | None = None) -> None:
        """Set a motor's temperature to ``temp_c`` (deg C); its own trip moves to ``trip_c`` (default: above
        ``temp_c``, so the motor keeps running and only the host's check can see it)."""
        with self.lock:
            m = self.motor(joint)
            m.trip_c = max(OVER_TEMP_C, temp_c + 10.0) if trip_c is None else float(trip_c)
            m.temp_c = float(temp_c)

    def cool(self, joint: int | str) -> None:
        """Bring a motor back to ambient temperature (so a latched over-temperature can be cleared)."""
        with self.lock:
            self.motor(joint).temp_c = AMBIENT_C

    def press_estop(self, pressed: bool = True) -> None:
        """Press (or release) the hardware e-stop wired to the ADC node."""
        self.estop_pressed = pressed

    def set_arm_lengths_mm(self, upper_arm_mm: float, forearm_mm: float) -> None:
        """Slide the two extensions (the rheostat voltages follow through the true fits)."""
        self.upper_arm_mm, self.forearm_mm = upper_arm_mm, forearm_mm

    # --- service thread -----------------------------------------------------------------------------
    def _serve(self, name: str, bus: can.BusABC) -> None:
        mine = [m for m in self.motors if m.bus == name]
        adc = self.config.arm_sensor is not None and self.config.arm_sensor.bus == name
        while not self._stop.is_set():
            try:
                msg = bus.recv(timeout=0.002)
            except can.CanError:
                return
            now = time.monotonic()
            with self.lock:
                t0, c0 = time.perf_counter_ns(), time.thread_time_ns()
                while msg is not None:
                    self.frames_in += 1
                    self._dispatch(bus, mine, msg, now)
                    # everything already queued first: frames that waited out a pause of this process were
                    # on the wire in time, and a motor's own timeout must not fire on them
                    try:
                        msg = bus.recv(timeout=0.0)
                    except can.CanError:
                        return
                self._housekeep(bus, mine, adc)
                self.busy_ns += time.perf_counter_ns() - t0
                self.busy_cpu_ns += time.thread_time_ns() - c0

    def _serve_all(self) -> None:
        """One thread for every bus with a file descriptor: wait on all, answer whatever any of them holds."""
        arm = self.config.arm_sensor
        plan = [(bus, [m for m in self.motors if m.bus == name], arm is not None and arm.bus == name)
                for name, bus in self._buses.items()]
        fds = [bus.fileno() for bus, _, _ in plan]
        while not self._stop.is_set():
            try:
                select.select(fds, [], [], 0.002)
            except (OSError, ValueError):  # a socket closed under us: the simulator is closing
                return
            now = time.monotonic()
            with self.lock:
                t0, c0 = time.perf_counter_ns(), time.thread_time_ns()
                got = True
                while got:  # until no bus holds a frame: a tick's frames on the other bus come in meanwhile
                    got = False
                    for bus, mine, _ in plan:
                        try:
                            msg = bus.recv(timeout=0.0)
                            while msg is not None:
                                got = True
                                self.frames_in += 1
                                self._dispatch(bus, mine, msg, now)
                                msg = bus.recv(timeout=0.0)
                        except can.CanError:
                            return
                for bus, mine, adc in plan:
                    self._housekeep(bus, mine, adc)
                self.busy_ns += time.perf_counter_ns() - t0
                self.busy_cpu_ns += time.thread_time_ns() - c0

    def _housekeep(self, bus, mine, adc: bool) -> None:
        """After a bus's frames: the motors' own CAN timeout, a batch that waited too long, the ADC node."""
        now = time.monotonic()
        for m in mine:  # the motors' own CAN timeout
            to = m.timeout_s()
            if to > 0 and m.active and now - m.last_rx > to:
                if m.protocol == "damiao":
                    m.latch(0xD)
                else:
                    m.rs_mode = rs.MODE_RESET
                    m.enabled = False
                    m.tau_motor = 0.0
        if self._batch and now - self._batch_t0 > BATCH_WAIT_S:
            self._step_all(timed_out=True)  # a motor stayed silent this tick: the others' replies go out anyway
        if adc:
            self._maybe_send_adc(bus, mine, now)

    def _send(self, bus: can.BusABC, m: SimMotor | None, frame: tuple[int, bool, bytes]) -> None:
        arb, ext, data = frame
        if m is not None:
            if getattr(m, "bus_off_report", False):  # the controller's report, once, in place of the reply
                m.bus_off_report = False
                self._put(bus, CAN_ERR_BUSOFF, False, b"\0" * 8, True)
                return
            if m.silent or m.comm_loss or m.bus_off:
                return
            if m.corrupt_n > 0:
                m.corrupt_n -= 1
                data = data[:4]
            elif m.error_frame_n > 0:
                m.error_frame_n -= 1
                body = m.error_frame_data if m.error_frame_data is not None else data[:1] + b"\xff" * 7
                self._put(bus, arb, ext, body, True)
                return
        self._put(bus, arb, ext, data, False)
        if m is not None and m.error_burst_n > 0:
            m.error_burst_n -= 1
            self._put(bus, arb, ext, data[:1] + b"\xff" * 7, True)

    def _flush(self, out: list) -> None:
        """Send held (bus, id, extended, data, error) frames: one burst per bus where the bus carries bursts
        (the loopback bus, packed straight from the fields), else one :class:`can.Message` at a time.

        The buses go in the reverse order of the tick's commands: the driver reads its buses in the order it
        wrote them, so the bus it waits on first gets its frames last and the driver wakes once, with every
        reply there (as two real buses answer at about the same time), not once per bus."""
        for bus in reversed({id(f[0]): f[0] for f in out}.values()):
            frames = [f[1:] for f in out if f[0] is bus]
            if not callable(getattr(bus, "send_frames", None)):
                for arb, ext, data, err in frames:
                    self._transmit(bus, arb, ext, data, err)
                continue
            for i in range(0, len(frames), MAX_BURST):
                chunk = frames[i:i + MAX_BURST]
                try:
                    bus.send_frames(chunk)
                    self.frames_out += len(chunk)
                except can.CanError:
                    pass

    def _put(self, bus: can.BusABC, arb: int, ext: bool, data: bytes, err: bool) -> None:
        """Send a frame now, or hold it for the burst of this tick's replies."""
        if self._outbox is not None:
            self._outbox.append((bus, arb, ext, data, err))
            return
        self._transmit(bus, arb, ext, data, err)

    def _transmit(self, bus: can.BusABC, arb: int, ext: bool, data: bytes, err: bool) -> None:
        try:
            bus.send(can.Message(arbitration_id=arb, is_extended_id=ext, data=data, is_error_frame=err))
            self.frames_out += 1
        except can.CanError:
            pass

    def _dispatch(self, bus, mine, msg: can.Message, now: float) -> None:
        if msg.is_extended_id:
            _, data16, target = rs.split_id(msg.arbitration_id)
            for m in mine:
                if m.protocol == "robstride" and m.can_id == target and not m.comm_loss:
                    m.last_rx = now
                    self._robstride(bus, m, msg)
                    return
            return
        arb = msg.arbitration_id
        data = bytes(msg.data)
        if arb == dm.REGISTER_ID and len(data) == 8:
            cid = data[0] | (data[1] << 8)
            for m in mine:
                if m.protocol == "damiao" and m.can_id == cid and not m.comm_loss:
                    m.last_rx = now
                    self._damiao_register(bus, m, data)
                    return
            return
        for m in mine:
            if m.protocol == "damiao" and not m.comm_loss and (arb - m.can_id) in (0, 0x100, 0x200, 0x300):
                m.last_rx = now
                self._damiao_command(bus, m, arb - m.can_id, data)
                return

    # --- DAMIAO -------------------------------------------------------------------------------------
    def _damiao_feedback(self, bus, m: SimMotor) -> None:
        err = m.fault if m.fault else (dm.ERR_ENABLED if m.enabled else dm.ERR_DISABLED)
        self._send(bus, m, dm.encode_feedback(int(m.regs[dm.RID_MST_ID]), err, m.can_id, m.motor_q(), m.motor_dq(),
                                              m.tau_motor, m.mos_temp_c(), m.temp_c, m.damiao_limits()))

    def _damiao_command(self, bus, m: SimMotor, offset: int, data: bytes) -> None:
        code = dm.special_code(data)
        if code is not None:  # accepted on CAN_ID and on every mode's command id, like the vendor SDK
            if code == dm.ENABLE:
                m.enable_commands += 1
                m.enabled = m.fault == 0
            elif code == dm.DISABLE:
                m.disable_commands += 1
                m.enabled = False
                m.tau_motor = 0.0
            elif code == dm.SET_ZERO:
                m.zero_shift += m.motor_q()
            elif code == dm.CLEAR_ERROR:
                if m.fault == 0xC and m.temp_c > OVER_TEMP_C - 10.0:
                    pass  # the cause persists: stays latched
                else:
                    m.fault = 0
            self._damiao_feedback(bus, m)
            return
        if offset == 0 and len(data) == 8 and int(m.regs[dm.RID_CTRL_MODE]) == 1:
            c = dm.decode_mit(data, m.damiao_limits())
            m.cmd = (c.q_rad, c.dq_rad_s, c.kp, c.kd, c.tau_nm)
            if self._command(bus, m):
                return  # answered in the tick's burst
        self._damiao_feedback(bus, m)

    def _damiao_register(self, bus, m: SimMotor, data: bytes) -> None:
        op, rid = data[2], data[3]
        if op == dm.OP_REFRESH:
            self._damiao_feedback(bus, m)
            return
        if op == dm.OP_SAVE:
            if not m.enabled:
                m.flash_writes += 1
                self._send(bus, m, dm.encode_register_reply(int(m.regs[dm.RID_MST_ID]), m.can_id, op, rid, 0))
            return
        if rid not in m.regs:
            return  # unknown register: no echo
        old_mst = int(m.regs[dm.RID_MST_ID])
        old_cid = m.can_id
        if op == dm.OP_WRITE:
            m.regs[rid] = dm.decode_register(data).value
        elif op != dm.OP_READ:
            return
        self._send(bus, m, dm.encode_register_reply(old_mst, old_cid, op, rid, m.regs[rid]))
        m.can_id = int(m.regs[dm.RID_CAN_ID])

    # --- RobStride ----------------------------------------------------------------------------------
    def _rs_feedback(self, bus, m: SimMotor) -> None:
        mode = m.rs_mode
        self._send(bus, m, rs.encode_feedback(m.can_id, m.host_id, mode, m.fault, m.motor_q(), m.motor_dq(),
                                              m.tau_motor, m.temp_c, m.rs_limits))

    def _robstride(self, bus, m: SimMotor, msg: can.Message) -> None:
        ctype, data16, _ = rs.split_id(msg.arbitration_id)
        data = bytes(msg.data)
        if ctype != rs.T_MOTION:
            m.host_id = data16 & 0xFF
        if ctype == rs.T_GET_ID:
            self._send(bus, m, rs.encode_get_id_reply(m.can_id, m.uid))
        elif ctype == rs.T_MOTION:
            c = rs.decode_motion(msg.arbitration_id, data, m.rs_limits)
            m.cmd = (c.q_rad, c.dq_rad_s, c.kp, c.kd, c.torque_nm)
            if not self._command(bus, m):
                self._rs_feedback(bus, m)
        elif ctype == rs.T_ENABLE:
            m.enable_commands += 1
            if m.fault == 0:
                m.rs_mode = rs.MODE_RUN
            self._rs_feedback(bus, m)
        elif ctype == rs.T_STOP:
            m.disable_commands += 1
            m.rs_mode = rs.MODE_RESET
            m.tau_motor = 0.0
            if data[:1] == b"\x01" and not (m.fault & (1 << 2) and m.temp_c > OVER_TEMP_C - 10.0):
                m.fault = 0
            self._rs_feedback(bus, m)
        elif ctype == rs.T_SET_ZERO:
            if data[:1] == b"\x01":
                m.zero_shift += m.motor_q()
            self._rs_feedback(bus, m)
        elif ctype == rs.T_SET_ID:
            if m.rs_mode == rs.MODE_RESET:
                m.can_id = (data16 >> 8) & 0xFF
            self._send(bus, m, rs.encode_get_id_reply(m.can_id, m.uid))
        elif ctype == rs.T_READ_PARAM:
            index = data[0] | (data[1] << 8)
            if index == rs.P_MECH_POS:
                value = m.motor_q()
            elif index == rs.P_MECH_VEL:
                value = m.motor_dq()
            else:
                value = m.params.get(index)
            self._send(bus, m, rs.encode_read_param_reply(m.can_id, m.host_id, index, value))
        elif ctype == rs.T_WRITE_PARAM:
            index, value = rs.decode_param_request(data)
            if index in m.params and not (index == rs.P_RUN_MODE and m.rs_mode == rs.MODE_RUN):
                m.params[index] = value  # run_mode writes are ignored while enabled, as on some firmware
            self._rs_feedback(bus, m)
        elif ctype == rs.T_SAVE:
            m.flash_writes += 1
            self._rs_feedback(bus, m)

    def _report_fault(self, m: SimMotor) -> None:
        if m.protocol == "robstride" and m.bus in self._buses:
            self._send(self._buses[m.bus], m, rs.encode_fault_report(m.can_id, m.host_id, m.fault, 0))

    # --- physics --------------------------------------------------------------------------------------
    def _command(self, bus, m: SimMotor) -> bool:
        """A motion command for ``m`` arrived: join this tick's batch. True when the reply is deferred."""
        if not self._coupled:
            self._advance(m)
            return False
        if m.index < 0:
            return False  # an unexpected motor drives no joint of the model
        if m.index in self._batch:  # its next tick began before the batch filled: step what there is
            self._step_all()
        if not self._batch:
            self._batch_t0 = time.monotonic()
        self._batch.add(m.index)
        # answered at once with the state now (the last step's), as a motor answers with its current
        # measurement; the reply is held for the tick's burst
        self._outbox = self._held
        try:
            self._reply(bus, m)
        finally:
            self._outbox = None
        if self._batch >= self._expected:
            self._step_all()
        return True

    def _reply(self, bus, m: SimMotor) -> None:
        if m.protocol == "damiao":
            self._damiao_feedback(bus, m)
        else:
            self._rs_feedback(bus, m)

    def _step_all(self, timed_out: bool = False) -> None:
        """Send the tick's replies (built when each command arrived) and advance every joint one tick by the
        exo's forward dynamics under the tick's commands.

        On sockets (the simulator's own process) the replies go out first and the step runs while the driver
        reads them; on python-can's virtual bus (threads in the driver's process, one interpreter: no time to
        win) they go out after the step, so a reader in this process finds the step done. Either way a reply
        reports the state before this step. ``timed_out``: the batch waited :data:`BATCH_WAIT_S` for a motor
        that did not hear its command."""
        held, self._held = self._held, []
        if self._sockets:
            self._flush(held)
            held = None
        motors = self._joint_motors
        t_now = max(m.t_sim for m in motors)
        if t_now > self._t_cached + 0.5 * self.dt_s:
            self._refresh_shared(t_now)
        qv, dqv, ddq = self._qv, self._dqv, self._ddq
        c = self._cmd  # rows p_des, v_des, kp, kd, t_ff (motor frame); per-step copies of the motors' state
        for m in motors:
            i = m.index
            qv[i], dqv[i] = m.q, m.dq
            c[:, i] = m.cmd
            self._on[i] = 1.0 if m.active else 0.0
            self._zshift[i] = m.zero_shift
            self._temp[i] = m.temp_c
        t = self._t_motor
        cd.coupled_tick(*self._chain, self._aba_work, self._par, c, self._on, self._zshift, self._q_int,
                        self._dq_int, self.path is not None, self.dt_s, SUBSTEPS, AMBIENT_C, THERMAL_TAU_S, qv, dqv,
                        self._temp, t, self._tau_work, ddq)
        for m in motors:
            i = m.index
            m.q, m.dq = float(qv[i]), float(dqv[i])
            m.tau_motor = float(t[i])
            m.temp_c = float(self._temp[i])
            self.q_all[i] = m.q
            m.t_sim = t_now + self.dt_s
            if m.temp_c > m.trip_c and m.fault == 0:
                m.latch(0xC if m.protocol == "damiao" else 1 << 2)
        self.steps += 1
        if timed_out:  # a motor stopped hearing: the next batches do without it until it is commanded again
            self._expected = set(self._batch)
        else:
            self._expected |= self._batch
        self._batch.clear()
        if held is not None:
            self._flush(held)

    def _advance(self, m: SimMotor) -> None:
        if m.index < 0:
            return
        if m.t_sim > self._t_cached + 0.5 * self.dt_s:
            self._refresh_shared(m.t_sim)
        i = m.index
        op = 0.0
        if self.path is not None:
            op = m.operator_k * (self._q_int[i] - m.q) - m.operator_d * (m.dq - self._dq_int[i])
        m.step(self.dt_s, float(self.gravity_all[i]), op)
        self.q_all[i] = m.q

    def _refresh_shared(self, t: float) -> None:
        """Once per tick: gravity at the current posture and the wearer's intended posture."""
        self._t_cached = t
        if self.exo is None:
            return
        if self.config.simulator.gravity and not self._coupled:  # coupled: gravity is inside the ABA
            np.copyto(self.gravity_all, self.exo.gravity(self.q_all))
        if self.path is not None:
            self.path.sample(t, self._pos, self._vel)
            self._q_int_prev[:] = self._q_int
            self.exo.ik_position(self._pos, self._q_int_prev, self._q_int, iters=4)  # warm-started each tick
            np.subtract(self._q_int, self._q_int_prev, out=self._dq_int)
            self._dq_int /= self.dt_s

    # --- ADC node -----------------------------------------------------------------------------------
    def _maybe_send_adc(self, bus, mine, now: float) -> None:
        """Every 10 ms of simulated time (while the motors are driven) or of wall time (while idle)."""
        t_sim = max((m.t_sim for m in self.motors if m.index >= 0), default=0.0)
        due_sim = t_sim >= self._adc_next_t and t_sim > 0
        due_wall = now >= self._adc_next_wall
        if not (due_sim or due_wall) or self.adc_silent:
            return
        period = 1.0 / self.config.arm_sensor.rate_hz
        if due_sim:
            self._adc_next_t = t_sim + period
        self._adc_next_wall = now + period
        (su, iu), (sf, if_) = self.fits
        frame = alf.encode((self.upper_arm_mm - iu) / su, (self.forearm_mm - if_) / sf, self.estop_pressed,
                           self._adc_counter, self.adc_fault, self.config.arm_sensor.can_id)
        self._adc_counter = (self._adc_counter + 1) & 0xFF
        self._send(bus, None, frame)
