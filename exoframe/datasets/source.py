"""One recording read for a dataset: the per-tick arrays a dataset needs, the session and the episode markers.

:func:`read_source` reads the MCAP front to back, record by record (every chunk's CRC checked; the schema,
channel, metadata records parsed by the ``mcap`` library, the messages of the channels wanted taken in place:
:func:`_scan_chunk` says why), so a recording cut off by a kill (no footer, maybe a half-written last chunk)
gives every whole chunk before the cut; :attr:`Source.truncated` then says where it stopped. Only the channels
a dataset uses are decoded: ``/slave/joint_states``, ``/slave/joint_command``, ``/exo/joint_states``,
``/slave/wrench``, ``/episode`` (and ``/tf`` for the pose action). The per-tick arrays are cut to the ticks
every channel has.
"""

from __future__ import annotations

import io
import json
import math
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exoframe.recording import channels as C
from exoframe.recording.reader import RecordingError


@dataclass
class Source:
    """A recording's per-tick arrays (row k: tick k, at ``t_ns[k]``), its session and its episode markers."""

    path: Path
    session: dict
    t_ns: np.ndarray
    slave_q: np.ndarray  # (n, J) rad
    slave_qc: np.ndarray | None  # (n, J) commanded, rad (None: a recording from before /slave/joint_command)
    exo_q: np.ndarray  # (n, 7) rad
    arm_m: np.ndarray  # (n, 2) sensed upper-arm / forearm length, m (NaN: not sensed)
    wrench: np.ndarray  # (n, 6) N, N m, slave base frame
    target: np.ndarray | None  # (n, 7) scaled target pose (x, y, z m; qx, qy, qz, qw), slave base frame
    markers: list = field(default_factory=list)  # (t_ns, dict) in log-time order
    #: None for a whole file; else why and where the reading stopped
    truncated: str | None = None

    @property
    def slave_joints(self) -> list[str]:
        """The slave's joint names."""
        return list(self.session.get("slave_joints") or [])

    @property
    def exo_joints(self) -> list[str]:
        """The exoskeleton's actuated joint names."""
        return list(self.session.get("exo_joints") or [])

    @property
    def ticks(self) -> int:
        """Ticks with every channel's value."""
        return int(self.t_ns.shape[0])


def _joint_states(decode, datas: list, names: list[str]) -> np.ndarray:
    """(n, len(names)) positions of the named joints in each ``foxglove.JointStates`` message."""
    out = np.empty((len(datas), len(names)))
    if not datas:
        return out
    first = decode(datas[0])
    order = {j.name: k for k, j in enumerate(first.joints)}
    try:
        cols = [order[n] for n in names]
    except KeyError as err:
        raise RecordingError(f"joint {err} of the session description is not in the joint states") from None
    for i, d in enumerate(datas):
        js = decode(d).joints
        out[i] = [js[c].position for c in cols]
    return out


_OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_METADATA = 0x02, 0x03, 0x04, 0x05, 0x06, 0x0C
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_CHUNK_HEAD = struct.Struct("<QQQI")
_MAGIC = b"\x89MCAP0\r\n"


class _Chunk:
    """A chunk record's fields (the ``mcap`` library's names)."""

    def __init__(self, buf: bytes, body: int, end: int) -> None:
        (self.message_start_time, self.message_end_time, self.uncompressed_size,
         self.uncompressed_crc) = _CHUNK_HEAD.unpack_from(buf, body)
        k = body + _CHUNK_HEAD.size
        n = _U32.unpack_from(buf, k)[0]
        self.compression = buf[k + 4: k + 4 + n].decode()
        k += 4 + n
        size = _U64.unpack_from(buf, k)[0]
        if k + 8 + size > end:
            raise ValueError("chunk records overrun the chunk")
        self.data = buf[k + 8: k + 8 + size]


def _scan_file(path: Path, topic_of: dict, data: dict, times: dict, last: list, on_record) -> None:
    """Every top-level record of the MCAP at ``path`` in order: chunks scanned (:func:`_scan_chunk`), schema,
    channel, message and metadata records handed to ``on_record`` (parsed by the ``mcap`` library), the rest
    (message and chunk indexes, attachments, the summary) skipped. A record cut off by the file's end raises
    ``ValueError`` after everything before it was taken (a killed run's recording: its whole chunks)."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Channel, Message, Metadata, Schema

    buf = path.read_bytes()
    end = len(buf)
    pos = len(_MAGIC)
    parse = {_OP_SCHEMA: Schema.read, _OP_CHANNEL: Channel.read, _OP_METADATA: Metadata.read}
    while True:
        if pos + 9 > end:
            raise ValueError("no footer: the file ends inside the data section")
        op = buf[pos]
        length = _U64.unpack_from(buf, pos + 1)[0]
        body = pos + 9
        pos = body + length
        if pos > end:
            raise ValueError(f"a record (opcode {op:#x}) is cut off by the end of the file")
        if op == _OP_CHUNK:
            _scan_chunk(_Chunk(buf, body, pos), topic_of, data, times, last, on_record)
        elif op in parse:
            on_record(parse[op](ReadDataStream(io.BytesIO(buf[body:pos]))))
        elif op == _OP_MESSAGE:
            on_record(Message.read(ReadDataStream(io.BytesIO(buf[body:pos])), length))
        elif op == _OP_FOOTER:
            return


def _scan_chunk(chunk, topic_of: dict, data: dict, times: dict, last: list, on_record) -> None:
    """The messages of the wanted channels in one chunk (its CRC checked), appended to ``data`` / ``times``.

    The ``mcap`` library's stream reader builds a record object for every message of every channel and every
    message index (three quarters of an export's time, 60 s of 500 Hz exported at 30x real time in CPU time
    with it); this scan reads each message's channel id and log time in place and
    copies only the wanted ones. Schema and channel records (rare) are parsed by the ``mcap`` library."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Channel, Schema

    if chunk.compression == "lz4":
        import lz4.frame

        buf = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "zstd":
        import zstandard

        buf = zstandard.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    elif chunk.compression == "":
        buf = bytes(chunk.data)
    else:
        raise ValueError(f"unknown chunk compression {chunk.compression!r}")
    if chunk.uncompressed_crc and zlib.crc32(buf) != chunk.uncompressed_crc:
        raise ValueError(f"chunk CRC mismatch at t={chunk.message_start_time * 1e-9:.3f} s")
    pos, end = 0, len(buf)
    u16, u64 = _U16.unpack_from, _U64.unpack_from
    while pos < end:
        op = buf[pos]
        length = u64(buf, pos + 1)[0]
        body = pos + 9
        pos = body + length
        if op == _OP_MESSAGE:
            topic = topic_of.get(u16(buf, body)[0])
            if topic is not None:
                t = u64(buf, body + 6)[0]
                data[topic].append(buf[body + 22: pos])
                times[topic].append(t)
                last[0] = t
        elif op == _OP_CHANNEL:
            on_record(Channel.read(ReadDataStream(io.BytesIO(buf[body:pos]))))
        elif op == _OP_SCHEMA:
            on_record(Schema.read(ReadDataStream(io.BytesIO(buf[body:pos]))))


def _num(x) -> float:
    return math.nan if x is None else float(x)


def read_source(path: str | Path, pose: bool = False) -> Source:
    """Read ``path`` for a dataset (``pose``: also the scaled target pose from ``/tf``).

    Raises:
        RecordingError: not an MCAP file, not an exoframe recording, a newer format, or nothing readable.
    """
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap_protobuf.decoder import DecoderFactory

    p = Path(path)
    if not p.is_file():
        raise RecordingError(f"{p}: no such recording")
    with open(p, "rb") as f:
        if f.read(8) != b"\x89MCAP0\r\n":
            raise RecordingError(f"{p}: not an MCAP file (bad magic)")
    want = {C.SLAVE_JOINT_STATES, C.SLAVE_JOINT_COMMAND, C.EXO_JOINT_STATES, C.SLAVE_WRENCH, C.EPISODE}
    if pose:
        want.add(C.TF)
    schemas, topic_of, data, times = {}, {}, {t: [] for t in want}, {t: [] for t in want}
    decoders: dict[str, object] = {}
    session, truncated = None, None
    factory = DecoderFactory()
    last = [0]

    def on_record(rec) -> None:
        nonlocal session
        if isinstance(rec, Channel):
            if rec.topic in want:
                topic_of[rec.id] = rec.topic
                if rec.message_encoding == "protobuf":
                    decoders[rec.topic] = factory.decoder_for("protobuf", schemas[rec.schema_id])
        elif isinstance(rec, Schema):
            schemas[rec.id] = rec
        elif isinstance(rec, Message):
            topic = topic_of.get(rec.channel_id)
            if topic is not None:
                data[topic].append(rec.data)
                times[topic].append(rec.log_time)
                last[0] = rec.log_time
        elif isinstance(rec, Metadata) and rec.name == C.SESSION_METADATA:
            session = dict(rec.metadata)

    try:
        _scan_file(p, topic_of, data, times, last, on_record)
    except (McapError, ValueError) as err:
        truncated = f"cut off after t={last[0] * 1e-9:.3f} s ({' '.join(str(err).split())})"
    if session is None:
        raise RecordingError(f"{p}: not an exoframe recording (no {C.SESSION_METADATA!r} metadata"
                             + (f"; {truncated}" if truncated else "") + ")")
    try:
        version = int(session.get("format_version", ""))
        sess = json.loads(session["session"])
    except (KeyError, ValueError) as err:
        raise RecordingError(f"{p}: unreadable {C.SESSION_METADATA!r} metadata: {err}") from err
    if version > C.FORMAT_VERSION:
        raise RecordingError(f"{p}: recording format version {version} is newer than this exoframe reads "
                             f"(up to {C.FORMAT_VERSION}); upgrade exoframe to read it")
    slave, exo = sess.get("slave_joints"), sess.get("exo_joints")
    if not slave or not exo:
        raise RecordingError(f"{p}: a dataset needs both stations (slave joints {slave}, exo joints {exo}): "
                             "a networked station's recording has one side only")
    per_tick = [C.SLAVE_JOINT_STATES, C.EXO_JOINT_STATES, C.SLAVE_WRENCH] + ([C.TF] if pose else [])
    has_cmd = bool(data[C.SLAVE_JOINT_COMMAND])
    if has_cmd:
        per_tick.append(C.SLAVE_JOINT_COMMAND)
    n = min(len(times[t]) for t in per_tick)
    t_ns = np.asarray(times[C.SLAVE_JOINT_STATES][:n], dtype=np.int64)
    for t in per_tick:
        if not np.array_equal(np.asarray(times[t][:n], dtype=np.int64), t_ns):
            raise RecordingError(f"{p}: channel {t} is not one message per tick (its times differ from "
                                 f"{C.SLAVE_JOINT_STATES}'s)")
    slave_q = _joint_states(decoders[C.SLAVE_JOINT_STATES], data[C.SLAVE_JOINT_STATES][:n], slave)
    slave_qc = (_joint_states(decoders[C.SLAVE_JOINT_COMMAND], data[C.SLAVE_JOINT_COMMAND][:n], slave)
                if has_cmd else None)
    exo_all = _joint_states(decoders[C.EXO_JOINT_STATES], data[C.EXO_JOINT_STATES][:n],
                            list(exo) + list(C.ARM_LENGTH_JOINTS))
    wrench = np.empty((n, 6))
    for i, d in enumerate(data[C.SLAVE_WRENCH][:n]):
        w = json.loads(d)
        fo, to = w["force"], w["torque"]
        wrench[i] = (_num(fo["x"]), _num(fo["y"]), _num(fo["z"]), _num(to["x"]), _num(to["y"]), _num(to["z"]))
    target = None
    if pose:
        target = np.full((n, 7), np.nan)
        dec = decoders[C.TF]
        for i, d in enumerate(data[C.TF][:n]):
            for tr in dec(d).transforms:
                if tr.child_frame_id == "target":
                    a, q = tr.translation, tr.rotation
                    target[i] = (a.x, a.y, a.z, q.x, q.y, q.z, q.w)
    markers = []
    if C.EPISODE in decoders:
        dec = decoders[C.EPISODE]
        for t, d in zip(times[C.EPISODE], data[C.EPISODE]):
            markers.append((int(t), json.loads(dec(d).message)))
    return Source(p, sess, t_ns, slave_q, slave_qc, exo_all[:, : len(exo)], exo_all[:, len(exo):], wrench, target,
                  markers, truncated)
