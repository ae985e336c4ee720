"""The ``aimech`` master's configuration: buses, per-joint motors, timing, arm-length node, simulator.

Joint <-> motor conventions (every motor reports its output shaft):

    q_joint_rad  = direction * q_motor_rad / gear + zero_offset_rad
    dq_joint     = direction * dq_motor / gear
    tau_motor_nm = direction * tau_joint_nm / gear          (kd_motor = kd_joint / gear**2)
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, field_validator, model_validator

from exoframe.kinds.base import PluginConfig

MOTOR_PROTOCOL = {"RS03": "robstride", "DM4340": "damiao", "DM4310": "damiao"}
#: python-can interfaces known to work with these motors (any python-can interface name is accepted)
COMMON_INTERFACES = ("socketcan", "pcan", "slcan", "kvaser", "virtual", "gs_usb", "canalystii", "ixxat", "vector")

#: the AIMech's joint ranges, rad (urdf/aimech_exo.urdf), shoulder to wrist
DEFAULT_RANGES_RAD = (
    (-0.7854, 2.9671), (-0.5236, 2.6180), (-1.2217, 1.5708), (0.0, 2.5307),
    (-1.3963, 1.3963), (-1.2217, 1.3963), (-0.6109, 0.3491),
)
DEFAULT_JOINT_NAMES = ("shoulder_flexion", "shoulder_abduction", "shoulder_rotation", "elbow_flexion",
                       "wrist_pronation", "wrist_flexion", "wrist_deviation")
DEFAULT_MODELS = ("RS03", "RS03", "RS03", "DM4340", "DM4310", "DM4310", "DM4310")
DEFAULT_KD = (0.3, 0.3, 0.2, 0.1, 0.02, 0.02, 0.02)
#: host-side limit on the temperatures each motor reports, deg C. shared/reference/can-protocols.md gives the
#: fields (DAMIAO feedback D6 MOS and D7 rotor temperature in deg C; RobStride type-2 temperature x 10) and the
#: motors' own latched trips (DAMIAO ERR B / C, RobStride fault bit 18) but no threshold values, so these are
#: the host's own: 80 deg C, 20 K below the 100 deg C trip the motor simulator models for the motors' own
#: protection. The host faults first, with the motor still under control. Lower per model as datasheets say.
DEFAULT_TEMPERATURE_LIMIT_C = {"RS03": 80.0, "DM4340": 80.0, "DM4310": 80.0}


class BusConfig(PluginConfig):
    """One CAN bus."""

    name: str = Field(min_length=1, description="bus name joints refer to, e.g. 'rs' or 'dm'")
    interface: str = Field("socketcan", min_length=1,
                           description="python-can interface: " + ", ".join(COMMON_INTERFACES) + ", ...")
    channel: str = Field("can0", min_length=1, description="interface channel, e.g. can0, PCAN_USBBUS1, /dev/ttyACM0")
    bitrate: int = Field(1_000_000, gt=0, le=1_000_000, description="nominal bit rate, bit/s (motors ship at 1 Mbit/s)")


class JointConfig(PluginConfig):
    """One actuated joint and its motor."""

    name: str = Field(description="joint name")
    motor: Literal["RS03", "DM4340", "DM4310"] = Field(description="motor model")
    bus: str = Field(description="name of the bus the motor is wired to")
    can_id: int = Field(ge=1, le=0x7F, description="motor CAN id (DAMIAO CAN_ID register 8; RobStride motor id)")
    host_id: int = Field(ge=0, le=0x7FF, description="RobStride: host id in requests (vendor tools 0xFD); "
                                                     "DAMIAO: MST_ID the motor answers on (register 7)")
    direction: Literal[1, -1] = Field(1, description="+1 or -1: motor sense relative to the joint")
    zero_offset_rad: float = Field(0.0, ge=-math.pi, le=math.pi, description="joint angle at motor zero, rad")
    gear: float = Field(1.0, gt=0.0, le=100.0, description="external transmission ratio motor:joint")
    q_min_rad: float = Field(description="joint range lower bound, rad")
    q_max_rad: float = Field(description="joint range upper bound, rad")
    kd_nm_s_per_rad: float = Field(0.0, ge=0.0, le=5.0, description="motor-side damping in every torque "
                                                                    "frame, N m s/rad at the joint")

    @model_validator(mode="after")
    def _range(self):
        if not self.q_min_rad < self.q_max_rad:
            raise ValueError(f"joint {self.name}: q_min_rad {self.q_min_rad} must be < q_max_rad {self.q_max_rad}")
        if self.motor != "RS03" and self.host_id > 0x7FF:
            raise ValueError(f"joint {self.name}: MST_ID 0x{self.host_id:X} must be an 11-bit id")
        if self.motor == "RS03" and self.host_id > 0xFF:
            raise ValueError(f"joint {self.name}: RobStride host id 0x{self.host_id:X} must be 0..0xFF")
        return self


class ArmSensorConfig(PluginConfig):
    """The ADC node carrying the two rheostat voltages and the e-stop (see arm_length_frame.py)."""

    bus: str = Field("dm", description="bus the ADC node is on")
    can_id: int = Field(0x0A0, ge=1, le=0x7FF, description="the node's 11-bit frame id")
    stale_s: float = Field(0.1, gt=0.0, le=5.0, description="no valid frame for this long (session time) "
                                                           "asserts the e-stop, s")
    rate_hz: float = Field(100.0, gt=0.0, le=1000.0, description="the node's send rate, Hz (for bus load)")


class SimulatorConfig(PluginConfig):
    """The motor simulator used when ``simulate = true``."""

    operator: Literal["none", "figure_eight"] = Field("figure_eight",
                                                      description="simulated wearer: none, or a hand drawing the "
                                                                  "demo's figure-eight through a joint impedance")
    width_m: float = Field(0.1, ge=0.0, le=0.4, description="figure-eight width, m")
    freq_hz: float = Field(0.5, ge=0.0, le=2.0, description="figure-eight frequency, Hz")
    operator_stiffness_nm_rad: list[float] = Field([150.0, 150.0, 100.0, 80.0, 10.0, 10.0, 10.0],
                                                   min_length=7, max_length=7,
                                                   description="wearer's joint stiffness toward the intended "
                                                               "posture, N m/rad")
    gravity: bool = Field(True, description="load each joint with the exo model's gravity torque")
    process: bool = Field(False, description="run the simulator in a process of its own, on UDP loopback buses "
                                             "(127.0.0.1, SocketCAN frame layout), so the stations' timing holds "
                                             "only the driver; false: threads in the stations' process on "
                                             "python-can's virtual bus")
    seed: int = Field(0, description="seed for UIDs and serial numbers")


def default_buses() -> list[BusConfig]:
    """The default two buses: RobStride on can0, DAMIAO on can1."""
    return [BusConfig(name="rs", channel="can0"), BusConfig(name="dm", channel="can1")]


def default_joints() -> list[JointConfig]:
    """The default configuration of the AIMech's seven joints (ids, ranges, damping)."""
    out = []
    for i, (name, model, (lo, hi), kd) in enumerate(zip(DEFAULT_JOINT_NAMES, DEFAULT_MODELS, DEFAULT_RANGES_RAD,
                                                       DEFAULT_KD)):
        rs = model == "RS03"
        cid = i + 1
        out.append(JointConfig(name=name, motor=model, bus="rs" if rs else "dm", can_id=cid,
                               host_id=0xFD if rs else cid + 0x10, q_min_rad=lo, q_max_rad=hi,
                               kd_nm_s_per_rad=kd))
    return out


class AimechConfig(PluginConfig):
    """Configuration of the ``aimech`` master (profile table ``[plugins.master.config]``)."""

    buses: list[BusConfig] = Field(default_factory=default_buses, min_length=1, max_length=4,
                                   description="CAN buses (default: RS03 on 'rs' can0, DAMIAO on 'dm' can1)")
    joints: list[JointConfig] = Field(default_factory=default_joints, min_length=7, max_length=7,
                                      description="the 7 actuated joints, shoulder to wrist")
    arm_sensor: ArmSensorConfig | None = Field(default_factory=ArmSensorConfig,
                                               description="arm-length ADC node; omit to report NaN lengths")
    simulate: bool = Field(False, description="start the in-process motor simulator on the (virtual) buses")
    simulator: SimulatorConfig = Field(default_factory=SimulatorConfig)
    reply_timeout_s: float = Field(0.002, gt=0.0, le=0.5, description="wait for a tick's replies, s")
    request_timeout_s: float = Field(0.05, gt=0.0, le=2.0, description="wait for a start-up request's reply, s")
    max_missed_replies: int = Field(5, ge=1, le=1000, description="consecutive missed replies that fault a joint")
    max_malformed_replies: int = Field(3, ge=1, le=1000,
                                       description="consecutive malformed replies (wrong length or id nibble) "
                                                   "that fault a joint")
    temperature_limit_c: dict[Literal["RS03", "DM4340", "DM4310"], float] = Field(
        default_factory=lambda: dict(DEFAULT_TEMPERATURE_LIMIT_C),
        description="host-side limit on each motor's reported temperatures (DAMIAO rotor and MOS, RobStride "
                    "motor), deg C, per motor model; above it the joint faults (code 42)")
    motor_can_timeout_s: float = Field(0.1, ge=0.0, le=10.0, description="motors' own command timeout, s (0 off)")
    torque_ramp_s: float = Field(1.0, ge=0.0, le=10.0, description="torque ramp-in after enable, s")
    bus_load_check: Literal["worst_case", "nominal"] = Field(
        "worst_case", description="refuse a rate whose load exceeds capacity with worst-case bit stuffing, or "
                                  "without stuffing")
    scan_ids: list[int] = Field([1, 0x7F], min_length=2, max_length=2,
                                description="[first, last] ids probed at start-up to find extra motors")

    @field_validator("temperature_limit_c")
    @classmethod
    def _temps(cls, v: dict) -> dict:
        out = dict(DEFAULT_TEMPERATURE_LIMIT_C)
        for model, limit in v.items():
            if not (math.isfinite(limit) and 0.0 < limit <= DEFAULT_TEMPERATURE_LIMIT_C[model]):
                raise ValueError(f"temperature_limit_c[{model!r}] = {limit}: must be finite, > 0 and <= "
                                 f"{DEFAULT_TEMPERATURE_LIMIT_C[model]:g} deg C (the default; it may be lowered)")
            out[model] = float(limit)
        return out

    @field_validator("scan_ids")
    @classmethod
    def _scan(cls, v: list[int]) -> list[int]:
        if not 1 <= v[0] <= v[1] <= 0x7F:
            raise ValueError(f"scan_ids {v}: need 1 <= first <= last <= 127")
        return v

    @model_validator(mode="after")
    def _consistent(self):
        names = [b.name for b in self.buses]
        if len(set(names)) != len(names):
            raise ValueError(f"bus names must be unique, got {names}")
        chans = [(b.interface, b.channel) for b in self.buses]
        if len(set(chans)) != len(chans):
            raise ValueError(f"two buses share an interface/channel: {chans}")
        for j in self.joints:
            if j.bus not in names:
                raise ValueError(f"joint {j.name}: bus {j.bus!r} is not configured; buses: {', '.join(names)}")
        jn = [j.name for j in self.joints]
        if len(set(jn)) != len(jn):
            raise ValueError(f"joint names must be unique, got {jn}")
        for bus in names:
            on = [j for j in self.joints if j.bus == bus]
            ids = [j.can_id for j in on]
            if len(set(ids)) != len(ids):
                raise ValueError(f"bus {bus}: duplicate motor CAN ids {sorted(ids)}")
            dm_cmd = {j.can_id + off for j in on if j.motor != "RS03" for off in (0, 0x100, 0x200, 0x300)}
            for j in on:
                if j.motor != "RS03" and (j.host_id in dm_cmd or j.host_id == 0x7FF):
                    raise ValueError(f"joint {j.name}: MST_ID 0x{j.host_id:X} collides with a DAMIAO command id "
                                     f"on bus {bus}; use e.g. CAN_ID + 0x10")
            mst = [j.host_id for j in on if j.motor != "RS03"]
            if len(set(mst)) != len(mst):
                raise ValueError(f"bus {bus}: DAMIAO MST_IDs must be unique per motor, got {[hex(m) for m in mst]}")
            if self.arm_sensor is not None and self.arm_sensor.bus == bus:
                if self.arm_sensor.can_id in dm_cmd or self.arm_sensor.can_id in mst:
                    raise ValueError(f"arm_sensor can_id 0x{self.arm_sensor.can_id:X} collides with a motor id "
                                     f"on bus {bus}")
        if self.arm_sensor is not None and self.arm_sensor.bus not in names:
            raise ValueError(f"arm_sensor: bus {self.arm_sensor.bus!r} is not configured; buses: {', '.join(names)}")
        if self.simulate:
            bad = [b.name for b in self.buses if b.interface != "virtual"]
            if bad:
                raise ValueError(f"simulate = true needs interface 'virtual' on every bus; not virtual: {bad}")
        return self
