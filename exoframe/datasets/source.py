"""One recording read for a dataset: the per-tick arrays a dataset needs, the session and the episode markers.

:func:`read_source` reads the MCAP front to back with the ``mcap`` library's stream reader (every chunk's CRC
checked), so a recording cut off by a kill (no footer, maybe a half-written last chunk) gives every whole chunk
before the cut; :attr:`Source.truncated` then says where it stopped. Only the channels a dataset uses are
decoded: ``/slave/joint_states``, ``/slave/joint_command``, ``/exo/joint_states``, ``/slave/wrench``,
``/episode`` (and ``/tf`` for the pose action). The per-tick arrays are cut to the ticks every channel has.
"""

from __future__ import annotations

import json
import math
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


def _num(x) -> float:
    return math.nan if x is None else float(x)


def read_source(path: str | Path, pose: bool = False) -> Source:
    """Read ``path`` for a dataset (``pose``: also the scaled target pose from ``/tf``).

    Raises:
        RecordingError: not an MCAP file, not an exoframe recording, a newer format, or nothing readable.
    """
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader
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
    last_ns = 0
    with open(p, "rb") as f:
        try:
            for rec in StreamReader(f, validate_crcs=True).records:
                if isinstance(rec, Message):
                    topic = topic_of.get(rec.channel_id)
                    if topic is not None:
                        data[topic].append(rec.data)
                        times[topic].append(rec.log_time)
                    last_ns = rec.log_time
                elif isinstance(rec, Channel):
                    if rec.topic in want:
                        topic_of[rec.id] = rec.topic
                        if rec.message_encoding == "protobuf":
                            decoders[rec.topic] = factory.decoder_for("protobuf", schemas[rec.schema_id])
                elif isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Metadata) and rec.name == C.SESSION_METADATA:
                    session = dict(rec.metadata)
        except (McapError, EOFError, ValueError, OSError) as err:
            truncated = (f"cut off after t={last_ns * 1e-9:.3f} s ({type(err).__name__}: "
                         f"{' '.join(str(err).split()) or 'end of file'})")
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
