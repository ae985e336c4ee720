"""RobStride RS03 private-protocol CAN codec (29-bit extended ids, DLC 8).

Extended id: ``type[28:24] | data16[23:8] | target[7:0]``. Motion frames are big-endian u16, parameters
little-endian. Pure functions from values to ``(arbitration_id, is_extended, data)`` and back; float fields
use the truncating mapping of :mod:`exoframe_aimech.float_mapping` and are clamped to their ranges.
"""

from __future__ import annotations

import struct
from typing import NamedTuple

from exoframe_aimech.float_mapping import float_to_uint, uint_to_float

# communication types
T_GET_ID = 0
T_MOTION = 1
T_FEEDBACK = 2
T_ENABLE = 3
T_STOP = 4
T_SET_ZERO = 6
T_SET_ID = 7
T_READ_PARAM = 17
T_WRITE_PARAM = 18
T_FAULT_REPORT = 21
T_SAVE = 22

DEFAULT_HOST_ID = 0xFD
FACTORY_MOTOR_ID = 0x7F
#: the id a type-0 reply is addressed to (the motor answers "to the bus", not to a host)
GET_ID_REPLY_TARGET = 0xFE


class Limits(NamedTuple):
    """RS03 type-1/type-2 ranges: position rad, velocity rad/s, torque N m, kp, kd (all symmetric but kp/kd)."""

    p_max: float = 12.57
    v_max: float = 20.0
    t_max: float = 60.0
    kp_max: float = 5000.0
    kd_max: float = 100.0


RS03_LIMITS = Limits()
#: firmware <= 0.3.0.5 scales position over +-12.5 rad
RS03_LIMITS_OLD_FIRMWARE = Limits(p_max=12.5)

# mode field of a feedback id
MODE_RESET = 0
MODE_CALIBRATION = 1
MODE_RUN = 2
MODE_NAMES = {0: "reset", 1: "calibration", 2: "run"}

#: fault bits of a type-2 id, as bit index within the 6-bit field (id bit 16 + i)
FAULT_BIT_MEANING = {
    5: "uncalibrated", 4: "stall / overload", 3: "encoder fault", 2: "over-temperature",
    1: "over-current", 0: "under-voltage",
}

# parameters
P_RUN_MODE = 0x7005
P_IQ_REF = 0x7006
P_SPD_REF = 0x700A
P_LIMIT_TORQUE = 0x700B
P_LOC_REF = 0x7016
P_LIMIT_SPD = 0x7017
P_LIMIT_CUR = 0x7018
P_MECH_POS = 0x7019
P_MECH_VEL = 0x701B
P_VBUS = 0x701C
P_LOC_KP = 0x701E
P_CAN_TIMEOUT = 0x7028
#: parameter value types: 'B' u8, 'I' u32, 'f' float32
PARAM_TYPES = {
    P_RUN_MODE: "B", P_IQ_REF: "f", P_SPD_REF: "f", P_LIMIT_TORQUE: "f", P_LOC_REF: "f", P_LIMIT_SPD: "f",
    P_LIMIT_CUR: "f", P_MECH_POS: "f", P_MECH_VEL: "f", P_VBUS: "f", P_LOC_KP: "f", P_CAN_TIMEOUT: "I",
}
#: canTimeout unit, s (20000 = 1 s)
CAN_TIMEOUT_UNIT_S = 50e-6


class Motion(NamedTuple):
    """A decoded type-1 motion command."""

    motor_id: int
    torque_nm: float
    q_rad: float
    dq_rad_s: float
    kp: float
    kd: float


class Feedback(NamedTuple):
    """A decoded type-2 feedback frame."""

    motor_id: int
    host_id: int
    mode: int
    fault_bits: int
    q_rad: float
    dq_rad_s: float
    torque_nm: float
    temp_c: float


class ParamReply(NamedTuple):
    """A decoded type-17 reply: ``ok`` False when the motor does not support the index."""

    motor_id: int
    host_id: int
    index: int
    ok: bool
    value: float | int


class FaultReport(NamedTuple):
    """A decoded type-21 fault report (raw vendor bit fields)."""

    motor_id: int
    host_id: int
    fault: int
    warning: int


def make_id(comm_type: int, data16: int, target: int) -> int:
    """Compose a 29-bit id from its three fields."""
    return ((comm_type & 0x1F) << 24) | ((data16 & 0xFFFF) << 8) | (target & 0xFF)


def split_id(arb_id: int) -> tuple[int, int, int]:
    """(type, data16, target) of a 29-bit id."""
    return (arb_id >> 24) & 0x1F, (arb_id >> 8) & 0xFFFF, arb_id & 0xFF


def comm_type(arb_id: int) -> int:
    """The communication type of an extended id."""
    return (arb_id >> 24) & 0x1F


def fault_names(fault_bits: int) -> str:
    """Human-readable list of the type-2 fault bits set, '' when none."""
    return ", ".join(FAULT_BIT_MEANING[b] for b in range(5, -1, -1) if fault_bits >> b & 1)


# ------------------------------------------------------------------------------------------- motion
def encode_motion(motor_id: int, torque_nm: float, q_rad: float, dq_rad_s: float, kp: float, kd: float,
                  limits: Limits = RS03_LIMITS) -> tuple[int, bool, bytes]:
    """Type 1: feed-forward torque in the id, target position/velocity and gains in the data (big-endian)."""
    t_u = float_to_uint(torque_nm, -limits.t_max, limits.t_max, 16)
    data = struct.pack(">HHHH",
                       float_to_uint(q_rad, -limits.p_max, limits.p_max, 16),
                       float_to_uint(dq_rad_s, -limits.v_max, limits.v_max, 16),
                       float_to_uint(kp, 0.0, limits.kp_max, 16),
                       float_to_uint(kd, 0.0, limits.kd_max, 16))
    return (T_MOTION << 24) | (t_u << 8) | (motor_id & 0xFF), True, data


def decode_motion(arb_id: int, data: bytes, limits: Limits = RS03_LIMITS) -> Motion:
    """Decode a type-1 command (what the motor sees)."""
    p_u, v_u, kp_u, kd_u = struct.unpack(">HHHH", bytes(data[:8]))
    return Motion(arb_id & 0xFF, uint_to_float((arb_id >> 8) & 0xFFFF, -limits.t_max, limits.t_max, 16),
                  uint_to_float(p_u, -limits.p_max, limits.p_max, 16),
                  uint_to_float(v_u, -limits.v_max, limits.v_max, 16),
                  uint_to_float(kp_u, 0.0, limits.kp_max, 16), uint_to_float(kd_u, 0.0, limits.kd_max, 16))


def encode_feedback(motor_id: int, host_id: int, mode: int, fault_bits: int, q_rad: float, dq_rad_s: float,
                    torque_nm: float, temp_c: float, limits: Limits = RS03_LIMITS) -> tuple[int, bool, bytes]:
    """Type 2 as the motor sends it (used by the simulator); temperature is sent as u16 of 0.1 degC."""
    arb = ((T_FEEDBACK << 24) | ((mode & 0x3) << 22) | ((fault_bits & 0x3F) << 16) | ((motor_id & 0xFF) << 8)
           | (host_id & 0xFF))
    temp_u = min(0xFFFF, max(0, int(temp_c * 10.0)))
    data = struct.pack(">HHHH",
                       float_to_uint(q_rad, -limits.p_max, limits.p_max, 16),
                       float_to_uint(dq_rad_s, -limits.v_max, limits.v_max, 16),
                       float_to_uint(torque_nm, -limits.t_max, limits.t_max, 16), temp_u)
    return arb, True, data


def decode_feedback(arb_id: int, data: bytes, limits: Limits = RS03_LIMITS) -> Feedback:
    """Decode a type-2 feedback frame (id fields and big-endian data)."""
    p_u, v_u, t_u, temp_u = struct.unpack(">HHHH", bytes(data[:8]))
    return Feedback((arb_id >> 8) & 0xFF, arb_id & 0xFF, (arb_id >> 22) & 0x3, (arb_id >> 16) & 0x3F,
                    uint_to_float(p_u, -limits.p_max, limits.p_max, 16),
                    uint_to_float(v_u, -limits.v_max, limits.v_max, 16),
                    uint_to_float(t_u, -limits.t_max, limits.t_max, 16), temp_u / 10.0)


# ------------------------------------------------------------------------------------------ control
def encode_get_id(motor_id: int, host_id: int = DEFAULT_HOST_ID) -> tuple[int, bool, bytes]:
    """Type 0: ask a motor for its 64-bit MCU UID."""
    return make_id(T_GET_ID, host_id, motor_id), True, bytes(8)


def encode_get_id_reply(motor_id: int, uid: int) -> tuple[int, bool, bytes]:
    """Type 0 reply from the motor: its id in bits 15..8, its UID (u64 little-endian) in the data."""
    return make_id(T_GET_ID, motor_id, GET_ID_REPLY_TARGET), True, struct.pack("<Q", uid)


def decode_get_id_reply(arb_id: int, data: bytes) -> tuple[int, int]:
    """(motor_id, uid) from a type-0 reply."""
    return (arb_id >> 8) & 0xFF, struct.unpack("<Q", bytes(data[:8]))[0]


def encode_enable(motor_id: int, host_id: int = DEFAULT_HOST_ID) -> tuple[int, bool, bytes]:
    """Type 3: enable (mode reset -> run); answered by type 2."""
    return make_id(T_ENABLE, host_id, motor_id), True, bytes(8)


def encode_stop(motor_id: int, host_id: int = DEFAULT_HOST_ID, clear_fault: bool = False) -> tuple[int, bool, bytes]:
    """Type 4: stop (run -> reset); with ``clear_fault`` also clears latched faults. Answered by type 2."""
    return make_id(T_STOP, host_id, motor_id), True, bytes((1 if clear_fault else 0, 0, 0, 0, 0, 0, 0, 0))


def encode_set_zero(motor_id: int, host_id: int = DEFAULT_HOST_ID) -> tuple[int, bool, bytes]:
    """Type 6: make the current position the mechanical zero. Answered by type 2."""
    return make_id(T_SET_ZERO, host_id, motor_id), True, bytes((1, 0, 0, 0, 0, 0, 0, 0))


def encode_set_id(motor_id: int, new_id: int, host_id: int = DEFAULT_HOST_ID) -> tuple[int, bool, bytes]:
    """Type 7: change the motor's CAN id (new id in id bits 23..16). Answered by type 0 from the new id."""
    if not 0 < new_id < 0xFE:
        raise ValueError(f"RobStride motor id {new_id} out of range; allowed 1..253")
    return make_id(T_SET_ID, (new_id << 8) | (host_id & 0xFF), motor_id), True, bytes(8)


def encode_save(motor_id: int, host_id: int = DEFAULT_HOST_ID) -> tuple[int, bool, bytes]:
    """Type 22: save parameters to flash. Answered by type 2."""
    return make_id(T_SAVE, host_id, motor_id), True, bytes((1, 2, 3, 4, 5, 6, 7, 8))


# --------------------------------------------------------------------------------------- parameters
def _param_bytes(index: int, value: float | int) -> bytes:
    kind = PARAM_TYPES.get(index, "f")
    if kind == "B":
        v = int(value)
        if not 0 <= v <= 0xFF:
            raise ValueError(f"parameter 0x{index:04X} is u8; {value} is out of 0..255")
        return bytes((v, 0, 0, 0))
    if kind == "I":
        v = int(value)
        if not 0 <= v <= 0xFFFFFFFF:
            raise ValueError(f"parameter 0x{index:04X} is u32; {value} is out of 0..4294967295")
        return struct.pack("<I", v)
    return struct.pack("<f", float(value))


def _param_value(index: int, raw: bytes) -> float | int:
    kind = PARAM_TYPES.get(index, "f")
    if kind == "B":
        return raw[0]
    if kind == "I":
        return struct.unpack("<I", raw)[0]
    return struct.unpack("<f", raw)[0]


def encode_read_param(motor_id: int, index: int, host_id: int = DEFAULT_HOST_ID) -> tuple[int, bool, bytes]:
    """Type 17: read parameter ``index``."""
    return make_id(T_READ_PARAM, host_id, motor_id), True, bytes((index & 0xFF, index >> 8, 0, 0, 0, 0, 0, 0))


def encode_read_param_reply(motor_id: int, host_id: int, index: int, value: float | int | None) -> tuple[int, bool, bytes]:
    """Type 17 reply (simulator); ``value`` None answers with the failure flag (unsupported index)."""
    status = 1 if value is None else 0
    raw = bytes(4) if value is None else _param_bytes(index, value)
    return (make_id(T_READ_PARAM, (status << 8) | (motor_id & 0xFF), host_id), True,
            bytes((index & 0xFF, index >> 8, 0, 0)) + raw)


def decode_read_param_reply(arb_id: int, data: bytes) -> ParamReply:
    """Decode a type-17 reply: status in id bits 23..16, value little-endian in bytes 4..7."""
    index = data[0] | (data[1] << 8)
    ok = ((arb_id >> 16) & 0xFF) == 0
    return ParamReply((arb_id >> 8) & 0xFF, arb_id & 0xFF, index, ok,
                      _param_value(index, bytes(data[4:8])) if ok else 0)


def encode_write_param(motor_id: int, index: int, value: float | int,
                       host_id: int = DEFAULT_HOST_ID) -> tuple[int, bool, bytes]:
    """Type 18: write parameter ``index`` to RAM (typed by index). Answered by type 2."""
    return (make_id(T_WRITE_PARAM, host_id, motor_id), True,
            bytes((index & 0xFF, index >> 8, 0, 0)) + _param_bytes(index, value))


def decode_param_request(data: bytes) -> tuple[int, float | int]:
    """(index, value) of a type 17/18 request (simulator side)."""
    index = data[0] | (data[1] << 8)
    return index, _param_value(index, bytes(data[4:8]))


def encode_fault_report(motor_id: int, host_id: int, fault: int, warning: int) -> tuple[int, bool, bytes]:
    """Type 21 from the motor: fault u32 LE then warning u32 LE."""
    return make_id(T_FAULT_REPORT, motor_id, host_id), True, struct.pack("<II", fault, warning)


def decode_fault_report(arb_id: int, data: bytes) -> FaultReport:
    """Decode a type-21 report."""
    fault, warning = struct.unpack("<II", bytes(data[:8]))
    return FaultReport((arb_id >> 8) & 0xFF, arb_id & 0xFF, fault, warning)
