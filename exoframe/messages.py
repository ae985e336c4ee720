"""The only two records that cross the link: :class:`MasterSample` (master→slave) and :class:`SlaveReport`.

Each is a fixed-size, versioned, little-endian binary record backed by one numpy structured array, so
stations write into attribute views in place (no allocation per tick), the in-process link copies one
buffer, and a networked link sends :meth:`to_bytes` / parses :meth:`from_bytes` without touching the
stations. Layout per record: ``magic`` (u16, 0xEF0F), ``version`` (u8), ``kind`` (u8), then the fields
below in order, no padding.
"""

from __future__ import annotations

import struct

import numpy as np

from exoframe.exceptions import LinkError

MAGIC = 0xEF0F
VERSION = 2  # 2: the passivity layer's energy fields (energy_j) on both records
KIND_MASTER_SAMPLE = 1
KIND_SLAVE_REPORT = 2
#: most slave joints a report can carry
MAX_SLAVE_DOF = 12

# flag bits, shared by both records
FLAG_ENGAGED = 1 << 0  # master: clutch engaged (teleoperation on)
FLAG_ESTOP = 1 << 1  # e-stop latched on the sending station
FLAG_FAULT = 1 << 2  # the sending station is in a fault (safe) state
FLAG_HOLDING = 1 << 3  # slave: holding position
FLAG_REACHED = 1 << 4  # slave: the mapping reached its target
FLAG_FEEDBACK_VALID = 1 << 5  # slave: wrench_n is a real estimate

_HEAD = struct.Struct("<HBB")
#: the header after magic/version/kind (offset 4): session_id, seq, t_send_s, echo_seq, echo_t_s, flags
_HEADER_FIELDS = struct.Struct("<IQdQdI")
#: what a sender writes each record (offset 8): seq, t_send_s, echo_seq, echo_t_s, flags (+ the slave's
#: fault_code, which follows flags)
_STAMP = struct.Struct("<QdQdI")
_SLAVE_STAMP = struct.Struct("<QdQdII")
_HEADER = [("magic", "<u2"), ("version", "u1"), ("kind", "u1"), ("session_id", "<u4"), ("seq", "<u8"),
           ("t_send_s", "<f8"), ("echo_seq", "<u8"), ("echo_t_s", "<f8"), ("flags", "<u4")]

MASTER_DTYPE = np.dtype(_HEADER + [
    ("q_rad", "<f8", (7,)),
    ("dq_rad_s", "<f8", (7,)),
    ("ee_pos_m", "<f8", (3,)),
    ("ee_quat_xyzw", "<f8", (4,)),
    ("arm_lengths_m", "<f8", (2,)),
    ("energy_j", "<f8", (3,)),
])

SLAVE_DTYPE = np.dtype(_HEADER + [
    ("fault_code", "<u4"),
    ("n_dof", "u1"),
    ("q_rad", "<f8", (MAX_SLAVE_DOF,)),
    ("ee_pos_m", "<f8", (3,)),
    ("ee_quat_xyzw", "<f8", (4,)),
    ("target_pos_m", "<f8", (3,)),
    ("wrench_n", "<f8", (6,)),
    ("energy_j", "<f8", (2,)),
])


# the one-call header read/write above relies on this layout (no padding)
assert all(MASTER_DTYPE.fields[f][1] == o and SLAVE_DTYPE.fields[f][1] == o for f, o in
           (("session_id", 4), ("seq", 8), ("t_send_s", 16), ("echo_seq", 24), ("echo_t_s", 32), ("flags", 40)))
assert SLAVE_DTYPE.fields["fault_code"][1] == 44


class MessageError(LinkError, ValueError):
    """A received byte string is not a valid record of the expected kind and version."""


class _Record:
    """Common machinery: one structured-array element, with scalar header fields as properties."""

    DTYPE: np.dtype
    KIND: int
    __slots__ = ("_arr", "_rec", "_raw", "_mv", "_session_id", "_seq", "_t_send", "_echo_seq", "_echo_t", "_flags")

    def __init__(self) -> None:
        self._arr = np.zeros(1, dtype=self.DTYPE)
        self._rec = self._arr[0]
        # a byte view of the same memory: copying it is ~10x cheaper than a structured assignment
        self._raw = self._arr.view(np.uint8)
        self._mv = memoryview(self._raw)  # for the header's one-call read and write (header(), stamp())
        # 1-element views of the header scalars: item get/set on these is ~10x cheaper than on the record
        a = self._arr
        self._session_id, self._seq, self._t_send = a["session_id"], a["seq"], a["t_send_s"]
        self._echo_seq, self._echo_t, self._flags = a["echo_seq"], a["echo_t_s"], a["flags"]
        self._arr["magic"] = MAGIC
        self._arr["version"] = VERSION
        self._arr["kind"] = self.KIND

    # header scalars ---------------------------------------------------------------------------------
    @property
    def session_id(self) -> int:
        """Session identifier (u32): a station accepts records of its own session only."""
        return self._session_id.item()

    @session_id.setter
    def session_id(self, v: int) -> None:
        self._session_id[0] = v

    @property
    def seq(self) -> int:
        """Sequence number (u64), +1 per record sent."""
        return self._seq.item()

    @seq.setter
    def seq(self, v: int) -> None:
        self._seq[0] = v

    @property
    def t_send_s(self) -> float:
        """Sender's clock at send time, s."""
        return self._t_send.item()

    @t_send_s.setter
    def t_send_s(self, v: float) -> None:
        self._t_send[0] = v

    @property
    def echo_seq(self) -> int:
        """The last sequence number received from the other side (for round trips)."""
        return self._echo_seq.item()

    @echo_seq.setter
    def echo_seq(self, v: int) -> None:
        self._echo_seq[0] = v

    @property
    def echo_t_s(self) -> float:
        """The other side's send time of that record, s (its clock)."""
        return self._echo_t.item()

    @echo_t_s.setter
    def echo_t_s(self, v: float) -> None:
        self._echo_t[0] = v

    @property
    def flags(self) -> int:
        """Bit set of ``FLAG_*``."""
        return self._flags.item()

    @flags.setter
    def flags(self, v: int) -> None:
        self._flags[0] = v

    def header(self) -> tuple[int, int, float, int, float, int]:
        """(session_id, seq, t_send_s, echo_seq, echo_t_s, flags) in one read: the receive path's
        (one unpack costs what one property read does)."""
        return _HEADER_FIELDS.unpack_from(self._mv, 4)

    # serialisation ----------------------------------------------------------------------------------
    @classmethod
    def nbytes(cls) -> int:
        """Size of the wire record, bytes."""
        return cls.DTYPE.itemsize

    def to_bytes(self) -> bytes:
        """The wire record (fixed size, little-endian)."""
        return self._arr.tobytes()

    def from_bytes(self, data: bytes | bytearray | memoryview) -> None:
        """Overwrite this record from wire bytes; raise :class:`MessageError` naming what is wrong."""
        n = self.DTYPE.itemsize
        if len(data) != n:
            raise MessageError(f"{type(self).__name__}: {len(data)} bytes, expected {n}")
        magic, version, kind = _HEAD.unpack_from(data)
        if magic != MAGIC:
            raise MessageError(f"{type(self).__name__}: bad magic 0x{magic:04X}, expected 0x{MAGIC:04X}")
        if version != VERSION:
            raise MessageError(f"{type(self).__name__}: version {version}, this build speaks {VERSION}")
        if kind != self.KIND:
            raise MessageError(f"{type(self).__name__}: kind {kind}, expected {self.KIND}")
        self._raw[:] = np.frombuffer(data, dtype=np.uint8)

    def copy_from(self, other: "_Record") -> None:
        """Copy every field from ``other`` (same type) in place."""
        np.copyto(self._raw, other._raw)


class MasterSample(_Record):
    """Master → slave, once per master tick.

    Array fields are views into the record (write into them with ``[:] =``):
    ``q_rad`` (7,) rad, ``dq_rad_s`` (7,) rad/s, ``ee_pos_m`` (3,) m and ``ee_quat_xyzw`` (4,) of the master
    end-effector in the exoskeleton base frame, ``arm_lengths_m`` (2,) m [upper arm, forearm], ``energy_j``
    (3,) the passivity layer's master port [E_in,M J, E_out,M J, the power scale lambda_f of the force path]
    (:mod:`exoframe.control.passivity`).
    """

    DTYPE = MASTER_DTYPE
    KIND = KIND_MASTER_SAMPLE
    __slots__ = ("q_rad", "dq_rad_s", "ee_pos_m", "ee_quat_xyzw", "arm_lengths_m", "energy_j")

    def __init__(self) -> None:
        super().__init__()
        r = self._rec
        self.q_rad = r["q_rad"]
        self.dq_rad_s = r["dq_rad_s"]
        self.ee_pos_m = r["ee_pos_m"]
        self.ee_quat_xyzw = r["ee_quat_xyzw"]
        self.ee_quat_xyzw[3] = 1.0
        self.arm_lengths_m = r["arm_lengths_m"]
        self.energy_j = r["energy_j"]

    def stamp(self, seq: int, t_send_s: float, echo_seq: int, echo_t_s: float, flags: int) -> None:
        """Write the per-send header fields in one go (the send path's; five property writes cost ~5x)."""
        _STAMP.pack_into(self._mv, 8, seq, t_send_s, echo_seq, echo_t_s, flags)


class SlaveReport(_Record):
    """Slave → master, once per slave tick.

    ``q_rad`` (MAX_SLAVE_DOF,) rad, of which the first ``n_dof`` are meaningful; ``ee_pos_m`` (3,) m and
    ``ee_quat_xyzw`` (4,) of the slave end-effector in the slave base frame; ``target_pos_m`` (3,) the
    mapping's target; ``wrench_n`` (6,) external wrench [N, N m] at the end-effector, expressed in the
    *master's* base frame (rotated by the mapping's R_ms^T on the slave side); ``energy_j`` (2,) the passivity
    layer's slave port [E_in,S J, E_out,S J]; ``fault_code``.
    """

    DTYPE = SLAVE_DTYPE
    KIND = KIND_SLAVE_REPORT
    __slots__ = ("q_rad", "ee_pos_m", "ee_quat_xyzw", "target_pos_m", "wrench_n", "energy_j", "_fault_code")

    def __init__(self) -> None:
        super().__init__()
        self._fault_code = self._arr["fault_code"]
        r = self._rec
        self.q_rad = r["q_rad"]
        self.ee_pos_m = r["ee_pos_m"]
        self.ee_quat_xyzw = r["ee_quat_xyzw"]
        self.ee_quat_xyzw[3] = 1.0
        self.target_pos_m = r["target_pos_m"]
        self.wrench_n = r["wrench_n"]
        self.energy_j = r["energy_j"]

    def stamp(self, seq: int, t_send_s: float, echo_seq: int, echo_t_s: float, flags: int,
              fault_code: int) -> None:
        """Write the per-send header fields and the fault code in one go (the send path's)."""
        _SLAVE_STAMP.pack_into(self._mv, 8, seq, t_send_s, echo_seq, echo_t_s, flags, fault_code)

    @property
    def n_dof(self) -> int:
        """How many entries of ``q_rad`` are meaningful."""
        return int(self._rec["n_dof"])

    @n_dof.setter
    def n_dof(self, v: int) -> None:
        if not 0 <= v <= MAX_SLAVE_DOF:
            raise ValueError(f"n_dof {v} outside 0..{MAX_SLAVE_DOF}")
        self._rec["n_dof"] = v

    @property
    def fault_code(self) -> int:
        """The slave's fault code, 0 when healthy."""
        return self._fault_code.item()

    @fault_code.setter
    def fault_code(self, v: int) -> None:
        self._fault_code[0] = v
