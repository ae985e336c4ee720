"""DAMIAO DM4310 / DM4340 "MIT"-mode CAN codec (11-bit standard ids, DLC 8 unless noted).

Pure functions from values to ``(arbitration_id, is_extended, data)`` and back. Layouts and scaling follow
``shared/reference/can-protocols.md``: truncating float->uint mapping, values clamped to their ranges.
The encoder never emits an MIT frame equal to a special command (``FF x7`` + ``FB..FE``): in that one
corner it lowers kp by one step (the only field that can break the pattern without changing the torque).
"""

from __future__ import annotations

import struct
from typing import NamedTuple

from exoframe_aimech.float_mapping import float_to_uint, uint_to_float

KP_MAX = 500.0
KD_MAX = 5.0
REGISTER_ID = 0x7FF
#: command-id offsets per control mode (added to CAN_ID)
MODE_OFFSET = {"mit": 0x000, "pos_vel": 0x100, "vel": 0x200, "pos_force": 0x300}

# special commands: FF FF FF FF FF FF FF xx
ENABLE = 0xFC
DISABLE = 0xFD
SET_ZERO = 0xFE
CLEAR_ERROR = 0xFB
SPECIAL_CODES = frozenset((ENABLE, DISABLE, SET_ZERO, CLEAR_ERROR))
SPECIAL_NAMES = {ENABLE: "enable", DISABLE: "disable", SET_ZERO: "set zero", CLEAR_ERROR: "clear error"}
_SPECIAL_PREFIX = b"\xff" * 7

# register opcodes
OP_READ = 0x33
OP_WRITE = 0x55
OP_SAVE = 0xAA
OP_REFRESH = 0xCC

# registers (RID)
RID_MST_ID = 7
RID_CAN_ID = 8
RID_TIMEOUT = 9
RID_CTRL_MODE = 10
RID_HW_VER = 13
RID_SW_VER = 14
RID_SN = 15
RID_PMAX = 21
RID_VMAX = 22
RID_TMAX = 23
RID_CAN_BAUD = 35
#: uint32 registers; every other register is float32
UINT_REGISTERS = frozenset((7, 8, 9, 10, 13, 14, 15, 16, 35, 36))
#: TIMEOUT register unit, s (20000 = 1 s)
TIMEOUT_UNIT_S = 50e-6

#: ERR nibble of a feedback frame
ERR_DISABLED = 0x0
ERR_ENABLED = 0x1
ERR_MEANING = {
    0x0: "disabled", 0x1: "enabled", 0x8: "over-voltage", 0x9: "under-voltage", 0xA: "over-current",
    0xB: "MOS over-temperature", 0xC: "rotor over-temperature", 0xD: "communication lost (CAN timeout)",
    0xE: "overload",
}
FAULT_ERRS = frozenset((0x8, 0x9, 0xA, 0xB, 0xC, 0xD, 0xE))

#: vendor default (PMAX rad, VMAX rad/s, TMAX N m); the driver reads the real ones from registers 21-23
DEFAULT_LIMITS = {"DM4310": (12.5, 30.0, 10.0), "DM4340": (12.5, 10.0, 28.0)}


class MitCommand(NamedTuple):
    """A decoded MIT command: desired position (rad), velocity (rad/s), gains and feed-forward torque (N m)."""

    q_rad: float
    dq_rad_s: float
    kp: float
    kd: float
    tau_nm: float


class Feedback(NamedTuple):
    """A decoded feedback frame (sent on MST_ID)."""

    err: int
    id_nibble: int
    q_rad: float
    dq_rad_s: float
    tau_nm: float
    t_mos_c: int
    t_rotor_c: int


class RegisterReply(NamedTuple):
    """A decoded register frame: target CAN_ID, opcode, register id and its value (int or float)."""

    can_id: int
    op: int
    rid: int
    value: float | int


# ---------------------------------------------------------------------------------------------- MIT
def pack_mit_uints(p_u: int, v_u: int, kp_u: int, kd_u: int, t_u: int) -> bytes:
    """The 8 MIT bytes from already-quantised fields (16/12/12/12/12 bits). No hazard check."""
    return bytes((p_u >> 8, p_u & 0xFF, v_u >> 4, ((v_u & 0xF) << 4) | (kp_u >> 8), kp_u & 0xFF,
                  kd_u >> 4, ((kd_u & 0xF) << 4) | (t_u >> 8), t_u & 0xFF))


def unpack_mit_uints(data: bytes) -> tuple[int, int, int, int, int]:
    """(p_u, v_u, kp_u, kd_u, t_u) from 8 MIT bytes."""
    return ((data[0] << 8) | data[1], (data[2] << 4) | (data[3] >> 4), ((data[3] & 0xF) << 8) | data[4],
            (data[5] << 4) | (data[6] >> 4), ((data[6] & 0xF) << 8) | data[7])


def encode_mit(can_id: int, q_rad: float, dq_rad_s: float, kp: float, kd: float, tau_nm: float,
               limits: tuple[float, float, float]) -> tuple[int, bool, bytes]:
    """An MIT command to motor ``can_id``; ``limits`` = (PMAX rad, VMAX rad/s, TMAX N m) read from the motor.

    Values are clamped to their ranges. Raises ``ValueError`` on NaN or when kp quantises above 0 with kd
    quantising to 0 (the motor's documented unstable case).
    """
    pmax, vmax, tmax = limits
    if q_rad != q_rad or dq_rad_s != dq_rad_s or kp != kp or kd != kd or tau_nm != tau_nm:
        raise ValueError("DAMIAO MIT: cannot encode NaN")
    # inlined float_to_uint (hot path): clamp, then floor((x - lo) / span * (2**bits - 1))
    p_u = int((min(max(q_rad, -pmax), pmax) + pmax) / (2.0 * pmax) * 65535)
    v_u = int((min(max(dq_rad_s, -vmax), vmax) + vmax) / (2.0 * vmax) * 4095)
    kp_u = int(min(max(kp, 0.0), KP_MAX) / KP_MAX * 4095)
    kd_u = int(min(max(kd, 0.0), KD_MAX) / KD_MAX * 4095)
    t_u = int((min(max(tau_nm, -tmax), tmax) + tmax) / (2.0 * tmax) * 4095)
    if kp_u and not kd_u:
        raise ValueError(f"DAMIAO MIT: kd must be > 0 while kp > 0 (got kp={kp}, kd={kd})")
    data = pack_mit_uints(p_u, v_u, kp_u, kd_u, t_u)
    if data[7] in SPECIAL_CODES and data[:7] == _SPECIAL_PREFIX:
        data = pack_mit_uints(p_u, v_u, kp_u - 1, kd_u, t_u)  # would read as enable/disable/zero/clear
    return can_id, False, data


def decode_mit(data: bytes, limits: tuple[float, float, float]) -> MitCommand:
    """Decode an MIT command (what the motor sees)."""
    pmax, vmax, tmax = limits
    p_u, v_u, kp_u, kd_u, t_u = unpack_mit_uints(data)
    return MitCommand(uint_to_float(p_u, -pmax, pmax, 16), uint_to_float(v_u, -vmax, vmax, 12),
                      uint_to_float(kp_u, 0.0, KP_MAX, 12), uint_to_float(kd_u, 0.0, KD_MAX, 12),
                      uint_to_float(t_u, -tmax, tmax, 12))


# ------------------------------------------------------------------------------------ fast codec
_tuple_new = tuple.__new__
_MIT_STRUCT = struct.Struct(">HHHH")
_FB_STRUCT = struct.Struct(">BHHBBB")


class MitCodec:
    """Per-motor MIT encoder / feedback decoder with the limits bound once (the driver's hot path).

    ``encode(can_id, q_rad, dq_rad_s, kp, kd, tau_nm)`` and ``decode_feedback(data)`` give exactly what
    :func:`encode_mit` / :func:`decode_feedback` give for the same ``limits`` (same operations, same order),
    including the NaN / kp-without-kd errors and the special-command guard; ``decode_fields(data)`` is
    ``decode_feedback`` as a plain tuple (same fields, same order; cheaper to build). The decoders need at
    least 8 bytes. All are plain functions stored on the instance (no bound-method or limits unpacking cost).
    """

    __slots__ = ("limits", "encode", "decode_feedback", "decode_fields")

    def __init__(self, limits: tuple[float, float, float]) -> None:
        self.limits = limits
        pmax, vmax, tmax = limits
        npmax, nvmax, ntmax = -pmax, -vmax, -tmax
        p2, v2, t2 = 2.0 * pmax, 2.0 * vmax, 2.0 * tmax
        # decode: u / (2**bits - 1) * (hi - lo) + lo with lo = -max, hi = max
        pspan, vspan, tspan = pmax - npmax, vmax - nvmax, tmax - ntmax
        kp_max, kd_max = KP_MAX, KD_MAX
        pack = _MIT_STRUCT.pack
        unpack = _FB_STRUCT.unpack_from
        tnew = _tuple_new
        fb_cls = Feedback

        def encode(can_id: int, q_rad: float, dq_rad_s: float, kp: float, kd: float,
                   tau_nm: float) -> tuple[int, bool, bytes]:
            # clamp; NaN passes every comparison untouched and makes int() raise
            q = npmax if q_rad < npmax else (pmax if q_rad > pmax else q_rad)
            dq = nvmax if dq_rad_s < nvmax else (vmax if dq_rad_s > vmax else dq_rad_s)
            tau = ntmax if tau_nm < ntmax else (tmax if tau_nm > tmax else tau_nm)
            kpc = 0.0 if kp < 0.0 else (kp_max if kp > kp_max else kp)
            kdc = 0.0 if kd < 0.0 else (kd_max if kd > kd_max else kd)
            try:
                p_u = int((q + pmax) / p2 * 65535)
                v_u = int((dq + vmax) / v2 * 4095)
                kp_u = int(kpc / kp_max * 4095)
                kd_u = int(kdc / kd_max * 4095)
                t_u = int((tau + tmax) / t2 * 4095)
            except ValueError:
                raise ValueError("DAMIAO MIT: cannot encode NaN") from None
            if kp_u and not kd_u:
                raise ValueError(f"DAMIAO MIT: kd must be > 0 while kp > 0 (got kp={kp}, kd={kd})")
            w1 = (v_u << 4) | (kp_u >> 8)
            w2 = ((kp_u & 0xFF) << 8) | (kd_u >> 4)
            w3 = ((kd_u & 0xF) << 12) | t_u
            if p_u == 0xFFFF and w1 == 0xFFFF and w2 == 0xFFFF and 0xFFFB <= w3 <= 0xFFFE:
                # would read as enable/disable/zero/clear: kp (0xFFF here) one step lower
                kp_u -= 1
                w1 = (v_u << 4) | (kp_u >> 8)
                w2 = ((kp_u & 0xFF) << 8) | (kd_u >> 4)
            return can_id, False, pack(p_u, w1, w2, w3)

        def decode_fields(data: bytes) -> tuple[int, int, float, float, float, int, int]:
            d0, p_u, w, b5, b6, b7 = unpack(data)
            return (d0 >> 4, d0 & 0xF, p_u / 65535 * pspan + npmax, (w >> 4) / 4095 * vspan + nvmax,
                    (((w & 0xF) << 8) | b5) / 4095 * tspan + ntmax, b6, b7)

        def decode_feedback(data: bytes) -> Feedback:
            return tnew(fb_cls, decode_fields(data))

        self.encode = encode
        self.decode_feedback = decode_feedback
        self.decode_fields = decode_fields

    def torque_encoder(self, kd: float, q_rad: float = 0.0, dq_rad_s: float = 0.0, kp: float = 0.0):
        """``f(can_id, tau_nm)`` giving exactly ``self.encode(can_id, q_rad, dq_rad_s, kp, kd, tau_nm)``.

        :meth:`torque_writer`'s frame as a tuple (a new buffer per call; the driver writes in place). Raises here
        the NaN / kp-without-kd ``ValueError`` that ``encode`` would raise.
        """
        write = self.torque_writer(kd, q_rad, dq_rad_s, kp)

        def encode_torque(can_id: int, tau_nm: float) -> tuple[int, bool, bytes]:
            buf = bytearray(8)
            return write(buf, can_id, tau_nm), False, bytes(buf)

        return encode_torque

    def torque_writer(self, kd: float, q_rad: float = 0.0, dq_rad_s: float = 0.0, kp: float = 0.0):
        """``f(buf, can_id, tau_nm) -> arbitration_id``: ``self.encode(can_id, q_rad, dq_rad_s, kp, kd, tau_nm)``'s
        frame written in place.

        The fixed fields are quantised once, so a call only maps the torque (what the driver sends every tick:
        torque plus damping). The 8 data bytes go into ``buf`` (a preallocated ``bytearray(8)``, e.g. a reused
        ``can.Message``'s ``data``); the return value is the frame's (standard) id. Bit-identical to ``encode``
        (same errors), without building a tuple or a bytes object per frame. Raises here the NaN /
        kp-without-kd ``ValueError`` that ``encode`` would raise.
        """
        encode = self.encode
        pmax, vmax, tmax = self.limits
        ntmax, t2 = -tmax, 2.0 * tmax
        _, _, fixed = encode(0, q_rad, dq_rad_s, kp, kd, 0.0)  # validates the fixed fields
        p_u, w1, w2, w3 = _MIT_STRUCT.unpack(fixed)
        if p_u == 0xFFFF and w1 == 0xFFFF and w2 >= 0xFFFE:
            def write_general(buf: bytearray, can_id: int, tau_nm: float) -> int:
                buf[:] = encode(can_id, q_rad, dq_rad_s, kp, kd, tau_nm)[2]
                return can_id

            return write_general
        kd_lo = w3 & 0xF000
        pack_into = _MIT_STRUCT.pack_into

        def write_torque(buf: bytearray, can_id: int, tau_nm: float) -> int:
            tau = ntmax if tau_nm < ntmax else (tmax if tau_nm > tmax else tau_nm)
            try:
                t_u = int((tau + tmax) / t2 * 4095)
            except ValueError:
                raise ValueError("DAMIAO MIT: cannot encode NaN") from None
            pack_into(buf, 0, p_u, w1, w2, kd_lo | t_u)
            return can_id

        return write_torque

    def __repr__(self) -> str:
        return f"MitCodec({self.limits!r})"


# ------------------------------------------------------------------------------------------ special
def encode_special(can_id: int, code: int, mode: str = "mit") -> tuple[int, bool, bytes]:
    """A special command (``ENABLE``, ``DISABLE``, ``SET_ZERO``, ``CLEAR_ERROR``) to ``can_id`` (+ mode offset)."""
    if code not in SPECIAL_CODES:
        raise ValueError(f"0x{code:02X} is not a DAMIAO special command; allowed: "
                         + ", ".join(f"0x{c:02X} ({n})" for c, n in SPECIAL_NAMES.items()))
    return can_id + MODE_OFFSET[mode], False, _SPECIAL_PREFIX + bytes((code,))


def special_code(data: bytes) -> int | None:
    """The special command a frame carries, or None if it is an ordinary frame."""
    if len(data) == 8 and data[7] in SPECIAL_CODES and bytes(data[:7]) == _SPECIAL_PREFIX:
        return data[7]
    return None


# ----------------------------------------------------------------------------------------- feedback
def encode_feedback(mst_id: int, err: int, can_id: int, q_rad: float, dq_rad_s: float, tau_nm: float,
                    t_mos_c: float, t_rotor_c: float, limits: tuple[float, float, float]) -> tuple[int, bool, bytes]:
    """A feedback frame as the motor sends it on ``mst_id`` (used by the simulator)."""
    pmax, vmax, tmax = limits
    p_u = float_to_uint(q_rad, -pmax, pmax, 16)
    v_u = float_to_uint(dq_rad_s, -vmax, vmax, 12)
    t_u = float_to_uint(tau_nm, -tmax, tmax, 12)
    tm = min(255, max(0, int(t_mos_c)))
    tr = min(255, max(0, int(t_rotor_c)))
    return mst_id, False, bytes(((err & 0xF) << 4 | (can_id & 0xF), p_u >> 8, p_u & 0xFF, v_u >> 4,
                                 ((v_u & 0xF) << 4) | (t_u >> 8), t_u & 0xFF, tm, tr))


def decode_feedback(data: bytes, limits: tuple[float, float, float]) -> Feedback:
    """Decode a feedback frame with the motor's (PMAX, VMAX, TMAX)."""
    pmax, vmax, tmax = limits
    p_u = (data[1] << 8) | data[2]
    v_u = (data[3] << 4) | (data[4] >> 4)
    t_u = ((data[4] & 0xF) << 8) | data[5]
    return Feedback(data[0] >> 4, data[0] & 0xF, uint_to_float(p_u, -pmax, pmax, 16),
                    uint_to_float(v_u, -vmax, vmax, 12), uint_to_float(t_u, -tmax, tmax, 12), data[6], data[7])


# ---------------------------------------------------------------------------------------- registers
def _reg_value_bytes(rid: int, value: float | int) -> bytes:
    if rid in UINT_REGISTERS:
        v = int(value)
        if not 0 <= v <= 0xFFFFFFFF:
            raise ValueError(f"register {rid} is uint32; {value} is out of 0..4294967295")
        return struct.pack("<I", v)
    return struct.pack("<f", float(value))


def encode_register_read(can_id: int, rid: int) -> tuple[int, bool, bytes]:
    """Read register ``rid`` of motor ``can_id`` (answered on MST_ID with the value)."""
    return REGISTER_ID, False, bytes((can_id & 0xFF, can_id >> 8, OP_READ, rid, 0, 0, 0, 0))


def encode_register_write(can_id: int, rid: int, value: float | int) -> tuple[int, bool, bytes]:
    """Write register ``rid`` (RAM) of motor ``can_id``; uint32 or float32 by register."""
    return REGISTER_ID, False, bytes((can_id & 0xFF, can_id >> 8, OP_WRITE, rid)) + _reg_value_bytes(rid, value)


def encode_save(can_id: int) -> tuple[int, bool, bytes]:
    """Save the registers to flash (motor disabled; flash wears out after ~10k writes)."""
    return REGISTER_ID, False, bytes((can_id & 0xFF, can_id >> 8, OP_SAVE, 0x01, 0, 0, 0, 0))


def encode_refresh(can_id: int) -> tuple[int, bool, bytes]:
    """Ask for a feedback frame without commanding anything."""
    return REGISTER_ID, False, bytes((can_id & 0xFF, can_id >> 8, OP_REFRESH, 0, 0, 0, 0, 0))


def encode_register_reply(mst_id: int, can_id: int, op: int, rid: int, value: float | int) -> tuple[int, bool, bytes]:
    """The motor's register echo on ``mst_id`` (used by the simulator)."""
    return mst_id, False, bytes((can_id & 0xFF, can_id >> 8, op, rid)) + _reg_value_bytes(rid, value)


def decode_register(data: bytes) -> RegisterReply:
    """Decode a register request or reply: (can_id, op, rid, value typed by register)."""
    rid = data[3]
    raw = bytes(data[4:8])
    value = struct.unpack("<I", raw)[0] if rid in UINT_REGISTERS else struct.unpack("<f", raw)[0]
    return RegisterReply(data[0] | (data[1] << 8), data[2], rid, value)


def matches_register_reply(data: bytes, can_id: int, op: int, rid: int) -> bool:
    """True if ``data`` (received on MST_ID) is the echo of register request (can_id, op, rid).

    Feedback and register echoes share MST_ID and cannot be told apart by content alone (D0 of a feedback
    frame can equal the id's low byte), so the driver matches a reply against the request it sent.
    """
    return (len(data) == 8 and data[0] == (can_id & 0xFF) and data[1] == (can_id >> 8) and data[2] == op
            and data[3] == rid)


# ------------------------------------------------------------------------------------ other modes
def encode_pos_vel(can_id: int, q_rad: float, dq_rad_s: float) -> tuple[int, bool, bytes]:
    """Position-velocity mode command: two little-endian float32 (rad, rad/s)."""
    return can_id + MODE_OFFSET["pos_vel"], False, struct.pack("<ff", q_rad, dq_rad_s)


def encode_vel(can_id: int, dq_rad_s: float) -> tuple[int, bool, bytes]:
    """Velocity mode command: one little-endian float32 (rad/s), DLC 4."""
    return can_id + MODE_OFFSET["vel"], False, struct.pack("<f", dq_rad_s)
