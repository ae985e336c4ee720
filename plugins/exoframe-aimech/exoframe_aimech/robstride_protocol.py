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


# ------------------------------------------------------------------------------------ fast codec
_tuple_new = tuple.__new__
_U16X4 = struct.Struct(">HHHH")


class MotionCodec:
    """Per-motor type-1 encoder / type-2 decoder with the limits bound once (the driver's hot path).

    ``encode(motor_id, torque_nm, q_rad, dq_rad_s, kp, kd)`` and ``decode_feedback(arb_id, data)`` give exactly
    what :func:`encode_motion` / :func:`decode_feedback` give for the same ``limits`` (same operations, same
    order, same clamping and NaN errors); ``decode_fields(arb_id, data)`` is ``decode_feedback`` as a plain
    tuple (same fields, same order; cheaper to build). All are plain functions stored on the instance.
    """

    __slots__ = ("limits", "encode", "decode_feedback", "decode_fields")

    def __init__(self, limits: Limits = RS03_LIMITS) -> None:
        self.limits = limits
        p_hi, v_hi, t_hi, kp_hi, kd_hi = limits.p_max, limits.v_max, limits.t_max, limits.kp_max, limits.kd_max
        p_lo, v_lo, t_lo, kp_lo, kd_lo = -p_hi, -v_hi, -t_hi, 0.0, 0.0
        p_sp, v_sp, t_sp, kp_sp, kd_sp = p_hi - p_lo, v_hi - v_lo, t_hi - t_lo, kp_hi - kp_lo, kd_hi - kd_lo
        pack = _U16X4.pack
        unpack = _U16X4.unpack_from
        tnew = _tuple_new
        fb_cls = Feedback
        reference = encode_motion

        def encode(motor_id: int, torque_nm: float, q_rad: float, dq_rad_s: float, kp: float,
                   kd: float) -> tuple[int, bool, bytes]:
            # float_to_uint inlined; NaN passes every comparison untouched and makes int() raise
            t = t_lo if torque_nm < t_lo else (t_hi if torque_nm > t_hi else torque_nm)
            q = p_lo if q_rad < p_lo else (p_hi if q_rad > p_hi else q_rad)
            dq = v_lo if dq_rad_s < v_lo else (v_hi if dq_rad_s > v_hi else dq_rad_s)
            kpc = kp_lo if kp < kp_lo else (kp_hi if kp > kp_hi else kp)
            kdc = kd_lo if kd < kd_lo else (kd_hi if kd > kd_hi else kd)
            try:
                t_u = int((t - t_lo) / t_sp * 65535)
                data = pack(int((q - p_lo) / p_sp * 65535), int((dq - v_lo) / v_sp * 65535),
                            int((kpc - kp_lo) / kp_sp * 65535), int((kdc - kd_lo) / kd_sp * 65535))
            except ValueError:
                reference(motor_id, torque_nm, q_rad, dq_rad_s, kp, kd, limits)  # raises the exact error
                raise
            return 0x1000000 | (t_u << 8) | (motor_id & 0xFF), True, data

        def decode_fields(arb_id: int, data: bytes) -> tuple[int, int, int, int, float, float, float, float]:
            p_u, v_u, t_u, temp_u = unpack(data)
            return ((arb_id >> 8) & 0xFF, arb_id & 0xFF, (arb_id >> 22) & 0x3, (arb_id >> 16) & 0x3F,
                    p_u / 65535 * p_sp + p_lo, v_u / 65535 * v_sp + v_lo, t_u / 65535 * t_sp + t_lo, temp_u / 10.0)

        def decode_feedback(arb_id: int, data: bytes) -> Feedback:
            return tnew(fb_cls, decode_fields(arb_id, data))

        self.encode = encode
        self.decode_feedback = decode_feedback
        self.decode_fields = decode_fields

    def torque_encoder(self, kd: float, q_rad: float = 0.0, dq_rad_s: float = 0.0, kp: float = 0.0):
        """``f(motor_id, torque_nm)`` giving exactly ``self.encode(motor_id, torque_nm, q_rad, dq_rad_s, kp, kd)``.

        :meth:`torque_writer`'s frame as a tuple (a new buffer per call; the driver writes in place). Raises here
        the NaN ``ValueError`` of a fixed field.
        """
        write = self.torque_writer(kd, q_rad, dq_rad_s, kp)

        def encode_torque(motor_id: int, torque_nm: float) -> tuple[int, bool, bytes]:
            buf = bytearray(8)
            return write(buf, motor_id, torque_nm), True, bytes(buf)

        return encode_torque

    def torque_writer(self, kd: float, q_rad: float = 0.0, dq_rad_s: float = 0.0, kp: float = 0.0):
        """``f(buf, motor_id, torque_nm) -> arbitration_id``: ``self.encode(motor_id, torque_nm, q_rad, dq_rad_s,
        kp, kd)``'s frame written in place.

        The data bytes (position, velocity, gains) are quantised once; a call only maps the torque into the id
        (what the driver sends every tick). The 8 fixed data bytes go into ``buf`` (a preallocated
        ``bytearray(8)``, e.g. a reused ``can.Message``'s ``data``); the return value is the frame's extended id,
        which carries the torque. Bit-identical to ``encode`` (same errors). Raises here the NaN ``ValueError`` of
        a fixed field.
        """
        _, _, data = self.encode(0, 0.0, q_rad, dq_rad_s, kp, kd)
        t_hi = self.limits.t_max
        t_lo = -t_hi
        t_sp = t_hi - t_lo

        def write_torque(buf: bytearray, motor_id: int, torque_nm: float) -> int:
            t = t_lo if torque_nm < t_lo else (t_hi if torque_nm > t_hi else torque_nm)
            try:
                t_u = int((t - t_lo) / t_sp * 65535)
            except ValueError:
                float_to_uint(torque_nm, t_lo, t_hi, 16)  # raises the exact error
                raise
            buf[:] = data
            return 0x1000000 | (t_u << 8) | (motor_id & 0xFF)

        return write_torque

    def __repr__(self) -> str:
        return f"MotionCodec({self.limits!r})"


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


def encode_read_param_reply(motor_id: int, host_id: int, index: int,
                            value: float | int | None) -> tuple[int, bool, bytes]:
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
