"""The AIMech motor driver: start-up sequence, per-tick torque write / feedback read, fault mapping, shutdown.

Start-up (:meth:`AimechDriver.start`): check the bus load at the tick rate; open the buses; find every motor
(probe ``scan_ids`` with both protocols on every bus: a missing or an extra motor is an error naming the id
and bus); read each motor's registers (DAMIAO PMAX/VMAX/TMAX, MST_ID, mode, firmware; RobStride run_mode,
torque limit, UID); check each joint's position lies inside its range (multi-turn position is lost at power
cycles); set the motors' own CAN timeouts; enable; one exchange holding the posture read before enable
(``hold_fn(q)``, the device's gravity torque there; zero torque without one). The torque then ramps in over
``torque_ramp_s`` of ticks: what is ramped is the request beyond the hold torque :meth:`write` is given, so
the device's own weight is carried from the first frame after enable (a ramped gravity compensation drops
the exoskeleton onto the operator's arm).

Per tick: :meth:`write` sends every joint's torque frame (t_ff = tau, kp = 0, kd = the joint's damping);
:meth:`read` collects the replies (up to ``reply_timeout_s``), the ADC node's frames, counts missed and bad
replies, and turns repeated misses, repeated malformed replies, a reported temperature over the host's limit
(``temperature_limit_c``, per motor model) or any motor error into a :class:`MotorFault`. CAN error frames and
remote frames never reach a decoder (dropped and counted on their bus, per tick and at start-up alike).

:meth:`close` disables every motor and is safe to call any number of times; it is registered with ``atexit``
and called on every start-up failure. If the host dies without it, the motors' own CAN timeout stops them.

Fault codes (``fault_code``): 1000 * (joint index + 1) + local code, local code = DAMIAO ERR (8..14), 20 + bit
for RobStride fault bits (20 under-voltage .. 25 uncalibrated), 29 RobStride type-21 report, 30 motor left
run/enable, 40 missed replies, 41 malformed replies, 42 reported temperature over the host limit; 8001 arm-length
node silent, 8002 arm-length ADC fault.
"""

from __future__ import annotations

import atexit
import math
import time
from dataclasses import dataclass

import can
import numpy as np

from exoframe import exceptions
from exoframe_aimech import arm_length_frame as alf
from exoframe_aimech import damiao_protocol as dm
from exoframe_aimech import robstride_protocol as rs
from exoframe_aimech.bus_load import check_bus_load
from exoframe_aimech.can_bus import FRAME_SIZE as _FRAME_SIZE
from exoframe_aimech.can_bus import CanBus
from exoframe_aimech.config import MOTOR_PROTOCOL, AimechConfig
from exoframe_aimech.loopback_bus import CAN_EFF_FLAG, CAN_EFF_MASK, CAN_ERR_FLAG, CAN_RTR_FLAG, CAN_SFF_MASK, FRAME

RANGE_TOLERANCE_RAD = 0.05
from exoframe_aimech.can_diagnostics import CAN_ERR_BUSOFF  # noqa: E402

_NOT_DATA = CAN_ERR_FLAG | CAN_RTR_FLAG  # id-word flags of frames that carry no reply
_unpack_frame = FRAME.unpack_from
CODE_FAULT_REPORT = 29
CODE_LEFT_ENABLE = 30
CODE_MISSED = 40
CODE_MALFORMED = 41
CODE_OVER_TEMPERATURE = 42
CODE_ARM_SILENT = 8001
CODE_ARM_ADC = 8002


class StartupError(exceptions.StartupError):
    """Start-up refused; the message names the joint, motor, id and bus and what is wrong."""


@dataclass(frozen=True)
class MotorFault:
    """A fault: which joint and motor, the code (see module docstring) and what it means."""

    joint: str
    motor: str
    can_id: int
    bus: str
    code: int
    meaning: str

    def __str__(self) -> str:
        return (f"joint {self.joint} ({self.motor} id {self.can_id} on bus {self.bus}): {self.meaning} "
                f"[code {self.code}]")


class JointChannel:
    """Per-joint driver state: ids, conventions, scaling limits and the latest reply."""

    def __init__(self, index: int, cfg, temp_limit_c: float = math.inf) -> None:
        self.index = index
        self.cfg = cfg
        self.name = cfg.name
        self.motor = cfg.motor
        self.protocol = MOTOR_PROTOCOL[cfg.motor]
        self.can_id = cfg.can_id
        self.host_id = cfg.host_id
        self.sign = cfg.direction / cfg.gear          # joint = sign * motor (+ offset)
        self.tau_sign = cfg.direction / cfg.gear       # tau_motor = tau_sign * tau_joint
        self._kd_motor = cfg.kd_nm_s_per_rad / cfg.gear ** 2
        self._limits_dm = dm.DEFAULT_LIMITS.get(cfg.motor, (12.5, 30.0, 10.0))
        self._limits_rs = rs.RS03_LIMITS
        self._rebuild_codec()
        self.firmware = ""
        self.uid = 0
        self.bus: CanBus | None = None
        self.route: BusRoute | None = None
        # this joint's torque frame, rewritten in place every tick (id and data): no message built per tick
        self.tx = can.Message(arbitration_id=0, is_extended_id=self.protocol == "robstride", data=bytearray(8))
        self.enabled = False
        self.pending = False  # a frame went out this tick and no reply came yet
        self.awaited = False  # counted in its bus's BusRoute.pending (the tick waits for it)
        self.missed = 0
        self.missed_total = 0
        self.malformed = 0    # consecutive malformed replies (reset by a good one)
        self.malformed_total = 0
        self.temp_limit_c = float(temp_limit_c)
        self.hot = False
        self.q_motor = 0.0
        self.dq_motor = 0.0
        self.tau_motor = 0.0
        self.temp_c = float("nan")
        self.temp_mos_c = float("nan")  # DAMIAO driver MOSFET temperature (RobStride: NaN, not reported)
        self.err = 0          # DAMIAO ERR nibble or RobStride fault bits of the last reply
        self.mode = 0         # RobStride mode of the last reply
        self.fault_report = None  # RobStride type-21 report not yet turned into a fault

    # the per-tick codec (torque frame with this joint's damping, feedback decoder) follows kd and the limits
    @property
    def kd_motor(self) -> float:
        """Damping in the motor frame, N m s/rad (the joint's damping over gear squared)."""
        return self._kd_motor

    @kd_motor.setter
    def kd_motor(self, value: float) -> None:
        self._kd_motor = value
        self._rebuild_codec()

    @property
    def limits_dm(self) -> tuple[float, float, float]:
        """DAMIAO MIT-frame scaling limits (PMAX rad, VMAX rad/s, TMAX N m)."""
        return self._limits_dm

    @limits_dm.setter
    def limits_dm(self, value: tuple[float, float, float]) -> None:
        self._limits_dm = value
        self._rebuild_codec()

    @property
    def limits_rs(self) -> rs.Limits:
        """RobStride frame scaling limits."""
        return self._limits_rs

    @limits_rs.setter
    def limits_rs(self, value: rs.Limits) -> None:
        self._limits_rs = value
        self._rebuild_codec()

    def _rebuild_codec(self) -> None:
        """``encode_torque(can_id, tau_motor)`` and ``decode_fields(...)`` for this joint's protocol."""
        kd = self._kd_motor
        if self.protocol == "damiao":
            codec = dm.MitCodec(self._limits_dm)
        else:
            codec = rs.MotionCodec(self._limits_rs)
        self.decode_fields = codec.decode_fields  # the protocol's Feedback fields as a plain tuple
        try:
            self.encode_torque = codec.torque_encoder(kd)
            self.write_torque = codec.torque_writer(kd)  # the same frame, into the joint's reused message
        except ValueError:  # invalid damping: raise from write(), as encoding it always did
            enc = codec.encode
            if self.protocol == "damiao":
                self.encode_torque = lambda can_id, tau: enc(can_id, 0.0, 0.0, 0.0, kd, tau)
            else:
                self.encode_torque = lambda can_id, tau: enc(can_id, tau, 0.0, 0.0, 0.0, kd)
            self.write_torque = lambda buf, can_id, tau: self.encode_torque(can_id, tau)[0]

    def joint_q(self, q_motor: float) -> float:
        """Joint angle, rad, from the motor angle ``q_motor`` (rad): direction, gear and zero offset."""
        return self.sign * q_motor + self.cfg.zero_offset_rad

    def describe(self) -> str:
        """The joint, motor, CAN id and bus, for messages."""
        bus = self.bus.describe() if self.bus else self.cfg.bus
        return f"joint {self.name} ({self.motor} id {self.can_id} on bus {bus})"


class BusRoute:
    """Where a bus's frames go, by id, without a dict per frame: RobStride joints by motor id (extended ids,
    bits 15..8), DAMIAO joints by MST_ID (standard ids); ``pending``: this tick's replies still awaited."""

    __slots__ = ("bus", "ext", "std", "arm", "pending", "joints", "tx")

    def __init__(self, bus: CanBus, arm: bool) -> None:
        self.bus = bus
        self.ext: list[JointChannel | None] = [None] * 256
        self.std: list[JointChannel | None] = [None] * 2048
        self.arm = arm  # the arm-length / e-stop node talks on this bus
        self.pending = 0
        self.joints: list[JointChannel] = []  # the joints on this bus, in configuration order
        self.tx: list[can.Message] = []       # their reused torque messages, sent as one burst where it can


class AimechDriver:
    """All seven motors of the AIMech on their buses.

    Per tick each joint's torque frame is written into its own preallocated ``can.Message`` and sent through
    python-can (the same code for SocketCAN, ``virtual`` and the simulator's loopback bus); the replies are
    awaited bus by bus with a blocking receive (``select`` on the interface's socket, or python-can's own wait;
    no polling) and read as SocketCAN ``can_frame`` records into each bus's reused buffer
    (:meth:`CanBus.recv_frames`: raw from SocketCAN's or the loopback bus's socket, no ``Message`` built; through
    python-can's ``recv`` on other interfaces).
    """

    def __init__(self, config: AimechConfig, dt_s: float, arm_fits=None) -> None:
        """``arm_fits``: ((slope_mm_per_v, intercept_mm) upper, (..) forearm) or None (lengths stay NaN)."""
        self.config = config
        self.dt_s = float(dt_s)
        self.joints = [JointChannel(i, j, config.temperature_limit_c[j.motor]) for i, j in enumerate(config.joints)]
        self.buses: dict[str, CanBus] = {}
        from exoframe_aimech.can_diagnostics import CanDiagnostics

        #: per-bus error frames, bus-off reports and transmit errors (filled as the buses open)
        self.can_diagnostics = CanDiagnostics(self.buses)
        self._bus_list: list[CanBus] = []
        self._routes: list[BusRoute] = []
        self.arm_fits = arm_fits
        self.arm_bus = config.arm_sensor.bus if config.arm_sensor else None
        self.arm_id = config.arm_sensor.can_id if config.arm_sensor else -1
        self.arm_lengths_m = np.full(2, np.nan)
        self.arm_last_t = -1.0
        self.arm_frames = 0
        self.arm_crc_errors = 0
        self.estop = False
        self.adc_fault = False
        self._arm_seen = False
        self.q_rad = np.zeros(7)
        self.dq_rad_s = np.zeros(7)
        self.tau_nm = np.zeros(7)
        self.temp_c = np.full(7, np.nan)
        self.fault: MotorFault | None = None
        self.faults: list[MotorFault] = []
        self.ticks = 0
        self.safe = False
        self.started = False
        self.closed = False
        self.loads = []

    # ============================================================================================ start
    def start(self, hold_fn=None) -> None:
        """Run the start-up sequence; on any failure every motor is disabled and the error re-raised.

        ``hold_fn(q_rad) -> tau_nm`` (7,) -> (7,): the torque that holds the posture read before enable
        (the device's gravity torque); the first torque frame after enable carries it. None: zero torque.
        """
        self.loads = check_bus_load(self.config, 1.0 / self.dt_s)
        atexit.register(self.close)
        try:
            self._open()
            self._discover()
            for jc in self.joints:
                self._configure(jc)
            for jc in self.joints:  # the posture the motors report while still disabled
                self.q_rad[jc.index] = jc.joint_q(jc.q_motor)
            hold = np.zeros(7)
            if hold_fn is not None:
                hold[:] = hold_fn(self.q_rad.copy())
                if not np.all(np.isfinite(hold)):
                    raise StartupError(f"hold torque at the start posture is not finite: {hold.tolist()}")
            for jc in self.joints:
                self._enable(jc)
            self._wait_arm_sensor()
            self.write(hold, hold)
            self.read(0.0)
            if self.fault is not None:
                raise StartupError(f"first exchange failed: {self.fault}")
            self.ticks = 0
            self.started = True
        except BaseException:
            self.close()
            raise

    def _open(self) -> None:
        for b in self.config.buses:
            bus = CanBus(b)
            self.buses[b.name] = bus
            self._bus_list.append(bus)
            self._routes.append(BusRoute(bus, b.name == self.arm_bus))
        for bus in self._bus_list:
            bus.drain()
        route_of = {r.bus.name: r for r in self._routes}
        for jc in self.joints:
            jc.bus = self.buses[jc.cfg.bus]
            jc.route = route_of[jc.cfg.bus]
            jc.route.joints.append(jc)
            jc.route.tx.append(jc.tx)
            if jc.protocol == "damiao":
                jc.route.std[jc.host_id & 0x7FF] = jc
            else:
                jc.route.ext[jc.can_id & 0xFF] = jc

    def _discover(self) -> None:
        """Probe every id with both protocols; compare who answered with the configuration."""
        lo, hi = self.config.scan_ids
        found = scan_buses(self._bus_list, range(lo, hi + 1), self.config.request_timeout_s)
        expected = {(jc.cfg.bus, jc.protocol, jc.can_id): jc for jc in self.joints}
        problems = []
        for jc in self.joints:
            hit = found.get((jc.cfg.bus, jc.protocol, jc.can_id))
            if hit is None:
                elsewhere = [f"{b}" for (b, p, i) in found if p == jc.protocol and i == jc.can_id and b != jc.cfg.bus]
                hint = (f"; a {jc.protocol} motor with that id answers on bus {', '.join(elsewhere)}"
                        if elsewhere else "")
                problems.append(f"{jc.describe()}: missing, no answer to a probe{hint}")
            elif jc.protocol == "damiao" and hit["reply_id"] != jc.host_id:
                problems.append(f"{jc.describe()}: answers on MST_ID 0x{hit['reply_id']:X}, "
                                f"configured 0x{jc.host_id:X}")
            elif jc.protocol == "robstride":
                jc.uid = hit["uid"]
        for key, hit in found.items():
            if key not in expected:
                bus, proto, cid = key
                problems.append(f"unexpected {proto} motor id {cid} on bus {self.buses[bus].describe()} "
                                f"(not in the configuration)")
        if problems:
            raise StartupError("motor discovery failed:\n  " + "\n  ".join(problems))

    # --- per-motor configuration -----------------------------------------------------------------------
    def _dm_reg(self, jc: JointChannel, frame, op: int, rid: int):
        mst = jc.host_id

        def match(msg):
            return (not msg.is_extended_id and msg.arbitration_id == mst
                    and dm.matches_register_reply(bytes(msg.data), jc.can_id, op, rid))

        msg = jc.bus.request(frame, match, self.config.request_timeout_s, f"register {rid} of {jc.describe()}")
        if msg is None:
            raise StartupError(f"{jc.describe()}: no answer to register {rid} "
                               f"{'read' if op == dm.OP_READ else 'write'}")
        return dm.decode_register(bytes(msg.data)).value

    def _dm_read(self, jc: JointChannel, rid: int):
        return self._dm_reg(jc, dm.encode_register_read(jc.can_id, rid), dm.OP_READ, rid)

    def _dm_write(self, jc: JointChannel, rid: int, value):
        got = self._dm_reg(jc, dm.encode_register_write(jc.can_id, rid, value), dm.OP_WRITE, rid)
        if (got != value) if isinstance(value, int) else abs(got - value) > 1e-6 * max(1.0, abs(value)):
            raise StartupError(f"{jc.describe()}: register {rid} write of {value} read back {got}")
        return got

    def _dm_feedback(self, jc: JointChannel, frame, what: str) -> dm.Feedback:
        def match(msg):
            return not msg.is_extended_id and msg.arbitration_id == jc.host_id and len(msg.data) == 8 \
                and not dm.matches_register_reply(bytes(msg.data), jc.can_id, dm.OP_READ, msg.data[3])

        msg = jc.bus.request(frame, match, self.config.request_timeout_s, f"{what} to {jc.describe()}")
        if msg is None:
            raise StartupError(f"{jc.describe()}: no feedback to {what}")
        return dm.decode_feedback(bytes(msg.data), jc.limits_dm)

    def _rs_request(self, jc: JointChannel, frame, want_type: int, what: str):
        def match(msg):
            return (msg.is_extended_id and rs.comm_type(msg.arbitration_id) == want_type
                    and ((msg.arbitration_id >> 8) & 0xFF) == jc.can_id)

        msg = jc.bus.request(frame, match, self.config.request_timeout_s, f"{what} to {jc.describe()}")
        if msg is None:
            raise StartupError(f"{jc.describe()}: no answer to {what}")
        return msg

    def _rs_param(self, jc: JointChannel, index: int):
        msg = self._rs_request(jc, rs.encode_read_param(jc.can_id, index, jc.host_id), rs.T_READ_PARAM,
                               f"parameter 0x{index:04X} read")
        r = rs.decode_read_param_reply(msg.arbitration_id, bytes(msg.data))
        if not r.ok:
            raise StartupError(f"{jc.describe()}: parameter 0x{index:04X} not supported by this firmware")
        return r.value

    def _configure(self, jc: JointChannel) -> None:
        """Registers, firmware, range check and CAN timeout of one (disabled) motor."""
        to_units = int(round(self.config.motor_can_timeout_s / dm.TIMEOUT_UNIT_S))
        if jc.protocol == "damiao":
            limits = tuple(float(self._dm_read(jc, rid)) for rid in (dm.RID_PMAX, dm.RID_VMAX, dm.RID_TMAX))
            if not all(x > 0 for x in limits):
                raise StartupError(f"{jc.describe()}: PMAX/VMAX/TMAX registers read {limits}; all must be > 0")
            jc.limits_dm = limits
            jc.firmware = f"hw {self._dm_read(jc, dm.RID_HW_VER)} sw {self._dm_read(jc, dm.RID_SW_VER)}"
            if int(self._dm_read(jc, dm.RID_CTRL_MODE)) != 1:
                self._dm_write(jc, dm.RID_CTRL_MODE, 1)
            self._dm_write(jc, dm.RID_TIMEOUT, to_units)
            fb = self._dm_feedback(jc, dm.encode_refresh(jc.can_id), "refresh")
            if fb.err in dm.FAULT_ERRS:
                raise StartupError(f"{jc.describe()}: latched fault ERR 0x{fb.err:X} "
                                   f"({dm.ERR_MEANING[fb.err]}); clear it first (exoframe aimech enable --clear)")
            self._update_dm(jc, fb)
        else:
            jc.firmware = f"uid {jc.uid:016X}"
            if int(self._rs_param(jc, rs.P_RUN_MODE)) != 0:
                self._rs_request(jc, rs.encode_stop(jc.can_id, jc.host_id), rs.T_FEEDBACK, "stop")
                self._rs_request(jc, rs.encode_write_param(jc.can_id, rs.P_RUN_MODE, 0, jc.host_id),
                                 rs.T_FEEDBACK, "run_mode write")
                if int(self._rs_param(jc, rs.P_RUN_MODE)) != 0:
                    raise StartupError(f"{jc.describe()}: run_mode stays != 0 (operation mode) after a write")
            self._rs_request(jc, rs.encode_write_param(jc.can_id, rs.P_CAN_TIMEOUT, to_units, jc.host_id),
                             rs.T_FEEDBACK, "canTimeout write")
            if int(self._rs_param(jc, rs.P_CAN_TIMEOUT)) != to_units:
                raise StartupError(f"{jc.describe()}: canTimeout did not read back as {to_units}")
            msg = self._rs_request(jc, rs.encode_stop(jc.can_id, jc.host_id), rs.T_FEEDBACK, "stop (state read)")
            fb = rs.decode_feedback(msg.arbitration_id, bytes(msg.data), jc.limits_rs)
            if fb.fault_bits:
                raise StartupError(f"{jc.describe()}: latched fault ({rs.fault_names(fb.fault_bits)}); clear it "
                                   f"first (exoframe aimech enable --clear)")
            self._update_rs(jc, fb)
        q = jc.joint_q(jc.q_motor)
        lo, hi = jc.cfg.q_min_rad, jc.cfg.q_max_rad
        if not lo - RANGE_TOLERANCE_RAD <= q <= hi + RANGE_TOLERANCE_RAD:
            raise StartupError(f"{jc.describe()}: reads {q:.3f} rad, outside its range [{lo:.3f}, {hi:.3f}] rad. "
                               f"Multi-turn position is not kept across power cycles: move the joint into range by "
                               f"hand with the motor off, or re-zero it (exoframe aimech zero {jc.name})")

    def _enable(self, jc: JointChannel) -> None:
        if jc.protocol == "damiao":
            fb = self._dm_feedback(jc, dm.encode_special(jc.can_id, dm.ENABLE), "enable")
            if fb.err != dm.ERR_ENABLED:
                raise StartupError(f"{jc.describe()}: did not enable: ERR 0x{fb.err:X} "
                                   f"({dm.ERR_MEANING.get(fb.err, '?')})")
            self._update_dm(jc, fb)
        else:
            msg = self._rs_request(jc, rs.encode_enable(jc.can_id, jc.host_id), rs.T_FEEDBACK, "enable")
            fb = rs.decode_feedback(msg.arbitration_id, bytes(msg.data), jc.limits_rs)
            if fb.mode != rs.MODE_RUN or fb.fault_bits:
                raise StartupError(f"{jc.describe()}: did not enter run mode (mode {rs.MODE_NAMES.get(fb.mode)}, "
                                   f"faults: {rs.fault_names(fb.fault_bits) or 'none'})")
            self._update_rs(jc, fb)
        jc.enabled = True

    def _wait_arm_sensor(self) -> None:
        if self.arm_bus is None:
            return
        bus = self.buses[self.arm_bus]
        route = next(r for r in self._routes if r.bus is bus)
        deadline = time.monotonic() + max(0.25, 3.0 / self.config.arm_sensor.rate_hz)
        while not self._arm_seen and time.monotonic() < deadline:
            msg = bus.recv(0.01)
            if msg is not None:
                self._handle(route, msg, 0.0)
        if not self._arm_seen:
            raise StartupError(f"arm-length node (id 0x{self.arm_id:03X}) silent on bus {bus.describe()}")

    # ============================================================================================ tick
    def write(self, tau_joint_nm: np.ndarray, hold_nm: np.ndarray | None = None) -> None:
        """Send every joint's torque frame; zero plus damping once faulted or safe.

        After start the part of ``tau_joint_nm`` beyond ``hold_nm`` (7,), N m (the device's gravity torque at
        the measured posture; None: zero) ramps in over ``torque_ramp_s``; ``hold_nm`` itself is sent whole.
        Each frame is written into the joint's own reused message (:attr:`JointChannel.tx`).
        """
        ramp_s = self.config.torque_ramp_s
        k = 1.0 if ramp_s <= 0 else min(1.0, self.ticks * self.dt_s / ramp_s)
        stop = self.safe or self.fault is not None
        if stop:
            k = 0.0
        ramped = k < 1.0 and hold_nm is not None and not stop
        self.ticks += 1
        for route in self._routes:
            every = True
            for jc in route.joints:
                if not jc.enabled:
                    every = False
                    continue
                tau = float(tau_joint_nm[jc.index])
                if ramped:
                    h = float(hold_nm[jc.index])
                    tau = h + k * (tau - h)
                else:
                    tau *= k
                # == dm.encode_mit(id, 0, 0, 0, kd, t, limits) / rs.encode_motion(id, t, 0, 0, 0, kd, limits)
                msg = jc.tx
                msg.arbitration_id = jc.write_torque(msg.data, jc.can_id, jc.tau_sign * tau)
            bus = route.bus
            if every and bus.bursts:  # the bus's frames in one write
                sent = bus.send_burst(route.tx)
                for jc in route.joints:
                    self._sent(jc, sent)
            else:
                for jc in route.joints:
                    if jc.enabled:
                        self._sent(jc, bus.send_message(jc.tx))

    def _sent(self, jc: JointChannel, sent: bool) -> None:
        # awaited: counted in its bus's replies still owed this tick. A joint that fell silent (its missed-reply
        # fault raised) is no longer waited for: its frames still go out and a reply, when one comes, is read,
        # but the other joints' ticks do not each spend reply_timeout_s on it
        awaited = sent and jc.missed < self.config.max_missed_replies
        if awaited != jc.awaited:  # a joint still awaited from an unread write is awaited once
            jc.route.pending += 1 if awaited else -1
            jc.awaited = awaited
        jc.pending = sent
        if not sent:
            self._miss(jc)

    def read(self, t_s: float) -> None:
        """Collect this tick's replies (up to ``reply_timeout_s``) and the ADC frames; update arrays and faults.

        The wait is bus by bus while the bus still owes replies, one blocking receive per datagram
        (:meth:`CanBus.recv_frames`: a ``select`` on the interface's socket, or python-can's own wait): the
        thread sleeps until frames arrive and never polls. Frames of the other buses queue meanwhile and are
        read after. Frames are decoded from the received ``struct can_frame`` records, no ``Message`` built.
        """
        deadline = time.monotonic() + self.config.reply_timeout_s
        for route in self._routes:
            bus = route.bus
            while route.pending > 0:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                n = bus.recv_frames(remaining)
                if not n:
                    break
                self._frames(route, n, t_s)
        for route in self._routes:  # what else arrived (the ADC node's frames, stray replies); never waits
            bus = route.bus
            n = bus.recv_frames(0.0)
            while n:
                self._frames(route, n, t_s)
                n = bus.recv_frames(0.0)
            route.pending = 0
            for jc in route.joints:
                jc.awaited = False
        self.can_diagnostics.tick(t_s)  # error-frame rate per bus (a warning event above the threshold)
        for jc in self.joints:
            if jc.pending:
                jc.pending = False
                self._miss(jc)
            if jc.fault_report is not None and jc.enabled:
                r = jc.fault_report
                jc.fault_report = None  # after this tick's type-2 frame, whose fault bits say more
                self._raise_fault(jc, CODE_FAULT_REPORT,
                                  f"fault report: fault 0x{r.fault:08X} warning 0x{r.warning:08X}")
            if (jc.temp_c > jc.temp_limit_c or jc.temp_mos_c > jc.temp_limit_c) and jc.enabled and not jc.hot:
                jc.hot = True  # recorded once (the fault latches)
                self._raise_fault(jc, CODE_OVER_TEMPERATURE,
                                  f"reported temperature over the host limit {jc.temp_limit_c:g} degC "
                                  f"(motor {jc.temp_c:g} degC, MOS {jc.temp_mos_c:g} degC)")
            i = jc.index
            self.q_rad[i] = jc.joint_q(jc.q_motor)
            self.dq_rad_s[i] = jc.sign * jc.dq_motor
            self.tau_nm[i] = jc.tau_motor / jc.tau_sign
            self.temp_c[i] = jc.temp_c
        if self.arm_bus is not None and self.started:
            if self.arm_last_t < 0:
                self.arm_last_t = t_s
            if t_s - self.arm_last_t > self.config.arm_sensor.stale_s:
                self.estop = True
                self._raise_fault(None, CODE_ARM_SILENT, f"arm-length / e-stop node silent for "
                                                         f"{t_s - self.arm_last_t:.3f} s (e-stop asserted)")

    def _miss(self, jc: JointChannel) -> None:
        jc.missed += 1
        jc.missed_total += 1
        if jc.missed == self.config.max_missed_replies and jc.enabled:  # once per run of misses
            if self.can_diagnostics.bus_off(jc.cfg.bus):  # the controller said why: the bus is off
                self._raise_fault(jc, CODE_MISSED, self.can_diagnostics.describe_bus_off(jc.cfg.bus))
            else:
                self._raise_fault(jc, CODE_MISSED, f"{jc.missed} consecutive missed replies")

    def _malformed(self, jc: JointChannel) -> None:
        jc.malformed += 1
        jc.malformed_total += 1
        if jc.malformed == self.config.max_malformed_replies and jc.enabled:  # once per run
            self._raise_fault(jc, CODE_MALFORMED, f"{jc.malformed} consecutive malformed replies")

    @staticmethod
    def _answered(route: BusRoute, jc: JointChannel) -> None:
        """``jc`` answered this tick: no longer pending, and no longer owed on its bus if it was awaited."""
        jc.pending = False
        if jc.awaited:
            jc.awaited = False
            route.pending -= 1

    def _malformed_reply(self, route: BusRoute, jc: JointChannel) -> None:
        """The joint answered, garbled: counted malformed and missed now (no good reading this tick), and the
        tick stops waiting for it (no reply_timeout_s spent on a reply that already came)."""
        self._malformed(jc)
        if jc.pending:
            self._answered(route, jc)
            self._miss(jc)

    def _frames(self, route: BusRoute, n: int, t_s: float) -> None:
        """Handle the ``n`` frames its bus's :meth:`CanBus.recv_frames` put in its ``rx``: error and remote
        frames counted and dropped (never decoded), data frames dispatched by id."""
        bus = route.bus
        rx = bus.rx
        for off in range(0, n * _FRAME_SIZE, _FRAME_SIZE):
            cid, dlc, data = _unpack_frame(rx, off)
            if cid & _NOT_DATA:
                if cid & CAN_ERR_FLAG:
                    bus.error_frames += 1
                    if cid & CAN_ERR_BUSOFF:
                        bus.bus_off_reports += 1
                else:
                    bus.remote_frames += 1
                continue
            bus.frames_received += 1
            self._frame(route, cid, dlc, data, t_s)

    def _handle(self, route: BusRoute, msg, t_s: float) -> None:
        """:meth:`_frame` for a python-can data frame (start-up and shutdown read through python-can)."""
        cid = msg.arbitration_id | CAN_EFF_FLAG if msg.is_extended_id else msg.arbitration_id
        data = bytes(msg.data)
        self._frame(route, cid, len(data), data.ljust(8, b"\0"), t_s)

    def _frame(self, route: BusRoute, cid: int, dlc: int, data: bytes, t_s: float) -> None:
        """One received data frame: SocketCAN id word ``cid`` (EFF flag and id), length ``dlc``, ``data`` (its
        8 data bytes, zero padded)."""
        if cid & CAN_EFF_FLAG:
            arb = cid & CAN_EFF_MASK
            jc = route.ext[(arb >> 8) & 0xFF]
            if jc is None:
                return
            ctype = (arb >> 24) & 0x1F
            if ctype == rs.T_FEEDBACK:
                if dlc != 8:
                    self._malformed_reply(route, jc)
                    return
                self._update_rs(jc, jc.decode_fields(arb, data))
                self._answered(route, jc)
                jc.missed = 0
                jc.malformed = 0
                if jc.enabled:
                    if jc.err:
                        self._raise_fault(jc, 20 + (jc.err.bit_length() - 1),
                                          f"motor fault: {rs.fault_names(jc.err)}")
                    elif jc.mode != rs.MODE_RUN:
                        self._raise_fault(jc, CODE_LEFT_ENABLE,
                                          f"motor left run mode (now {rs.MODE_NAMES.get(jc.mode, '?')}): "
                                          f"CAN timeout or reset")
            elif ctype == rs.T_FAULT_REPORT and dlc == 8:
                jc.fault_report = rs.decode_fault_report(arb, data)
            return
        arb = cid & CAN_SFF_MASK
        if arb == self.arm_id and route.arm:
            self._handle_arm(data if dlc == 8 else data[:dlc], t_s)
            return
        jc = route.std[arb]
        if jc is None:
            return
        if dlc != 8 or (data[0] & 0xF) != (jc.can_id & 0xF):
            self._malformed_reply(route, jc)
            return
        self._update_dm(jc, jc.decode_fields(data))
        self._answered(route, jc)
        jc.missed = 0
        jc.malformed = 0
        if jc.enabled:
            if jc.err in dm.FAULT_ERRS:
                self._raise_fault(jc, jc.err, f"motor error ERR 0x{jc.err:X}: {dm.ERR_MEANING[jc.err]}")
            elif jc.err != dm.ERR_ENABLED:
                self._raise_fault(jc, CODE_LEFT_ENABLE, f"motor dropped out of enable (ERR 0x{jc.err:X})")

    def _handle_arm(self, data: bytes, t_s: float) -> None:
        try:
            r = alf.decode(data)
        except alf.ArmLengthFrameError:
            self.arm_crc_errors += 1
            return
        self._arm_seen = True
        self.arm_frames += 1
        self.arm_last_t = t_s
        self.estop = r.estop
        self.adc_fault = r.adc_fault
        if r.adc_fault:
            self._raise_fault(None, CODE_ARM_ADC, "arm-length ADC reports an over-range / fault")
        if self.arm_fits is not None:
            (su, iu), (sf, if_) = self.arm_fits
            self.arm_lengths_m[0] = (su * r.upper_v + iu) * 1e-3
            self.arm_lengths_m[1] = (sf * r.forearm_v + if_) * 1e-3

    @staticmethod
    def _update_dm(jc: JointChannel, fb: tuple) -> None:
        """From a :class:`dm.Feedback` or its fields as a plain tuple (same order)."""
        err, _, jc.q_motor, jc.dq_motor, jc.tau_motor, t_mos_c, t_rotor_c = fb
        jc.temp_c = float(t_rotor_c)
        jc.temp_mos_c = float(t_mos_c)
        jc.err = err

    @staticmethod
    def _update_rs(jc: JointChannel, fb: tuple) -> None:
        """From a :class:`rs.Feedback` or its fields as a plain tuple (same order)."""
        _, _, jc.mode, jc.err, jc.q_motor, jc.dq_motor, jc.tau_motor, jc.temp_c = fb

    def _raise_fault(self, jc: JointChannel | None, code: int, meaning: str) -> None:
        if jc is None:
            f = MotorFault("-", "arm-length node", self.arm_id, self.arm_bus or "-", code, meaning)
        else:
            f = MotorFault(jc.name, jc.motor, jc.can_id, jc.cfg.bus, 1000 * (jc.index + 1) + code, meaning)
        if self.fault is None:
            self.fault = f
        if not self.faults or self.faults[-1] != f:
            self.faults.append(f)

    @property
    def fault_code(self) -> int:
        """The first fault's code, 0 while healthy."""
        return 0 if self.fault is None else self.fault.code

    # ========================================================================================= stopping
    def safe_stop(self) -> None:
        """Zero torque plus each joint's damping from now on (motors stay enabled). Never raises."""
        self.safe = True
        try:
            self.write(self.tau_nm * 0.0)
        except Exception:  # noqa: BLE001 - the safe state must not raise
            pass

    def disable_all(self) -> list[str]:
        """Disable every configured motor on every open bus (twice, in case a frame is lost); never raises.

        Returns the joints that did not confirm (no reply within the request timeout)."""
        unconfirmed = []
        for jc in self.joints:
            bus = self.buses.get(jc.cfg.bus)
            if bus is None:
                continue
            frame = (dm.encode_special(jc.can_id, dm.DISABLE) if jc.protocol == "damiao"
                     else rs.encode_stop(jc.can_id, jc.host_id))
            for _ in range(2):
                bus.send(frame)
            jc.enabled = False
        for route in self._routes:
            try:
                route.bus.collect(min(0.02, self.config.request_timeout_s),
                                  lambda m, r=route: self._handle(r, m, 0.0))
            except Exception:  # noqa: BLE001
                pass
        for jc in self.joints:
            if jc.protocol == "damiao" and jc.err == dm.ERR_ENABLED:
                unconfirmed.append(jc.name)
            if jc.protocol == "robstride" and jc.mode == rs.MODE_RUN:
                unconfirmed.append(jc.name)
        return unconfirmed

    def close(self) -> None:
        """Disable every motor and release the buses. Idempotent; never raises."""
        if self.closed:
            return
        self.closed = True
        try:
            self.disable_all()
        finally:
            for bus in self._bus_list:
                bus.close()
            try:
                atexit.unregister(self.close)
            except Exception:  # noqa: BLE001
                pass


# ================================================================================================= scan
def scan_buses(buses: list[CanBus], ids, timeout_s: float = 0.05) -> dict:
    """Probe ``ids`` with both protocols on every bus (read-only requests).

    Returns {(bus, protocol, can_id): info} with ``reply_id`` (DAMIAO MST_ID or RobStride reply target) and
    ``uid`` (RobStride).
    """
    found: dict = {}
    ids = list(ids)
    for bus in buses:
        for cid in ids:
            bus.send_or_raise(dm.encode_register_read(cid, dm.RID_CAN_ID), f"DAMIAO probe of id {cid}")
            bus.send_or_raise(rs.encode_get_id(cid), f"RobStride probe of id {cid}")

        def handle(msg, b=bus):
            data = bytes(msg.data)
            if msg.is_extended_id:
                if rs.comm_type(msg.arbitration_id) == rs.T_GET_ID and len(data) == 8:
                    mid, uid = rs.decode_get_id_reply(msg.arbitration_id, data)
                    if mid in ids:
                        found[(b.name, "robstride", mid)] = {"reply_id": msg.arbitration_id & 0xFF, "uid": uid}
            elif len(data) == 8 and data[2] == dm.OP_READ and data[3] == dm.RID_CAN_ID:
                cid = data[0] | (data[1] << 8)
                if cid in ids:
                    found[(b.name, "damiao", cid)] = {"reply_id": msg.arbitration_id, "uid": 0}

        bus.collect(timeout_s, handle)
    return found
