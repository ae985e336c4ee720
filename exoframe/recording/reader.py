"""Reading an exoframe recording back with the ``mcap`` reader: checks, ``record info``, ``record export``.

:class:`Recording` opens a file and refuses, with one line naming the file (:class:`RecordingError`), a file that
is not MCAP, a corrupt one (a record or chunk CRC that does not check) and one from a newer format version than
:data:`~exoframe.recording.channels.FORMAT_VERSION`. A truncated one (no footer: a killed run) is read up to its
last whole record (:mod:`exoframe.recording.recover`: a clean copy in a temporary file, for the object's life);
:attr:`Recording.truncated` then says what was cut, and ``exoframe record recover`` writes that copy for keeps.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from exoframe.recording import channels as C
from exoframe.recording.model_check import RecordingError  # noqa: E402,F401 - defined beside the joint check

#: the MCAP magic that opens and closes a complete file
MAGIC = b"\x89MCAP0\r\n"


def _json_factory():
    from mcap.decoder import DecoderFactory

    class JsonDecoderFactory(DecoderFactory):
        """Decodes the recording's ``json`` channels."""

        def decoder_for(self, message_encoding, schema):
            return json.loads if message_encoding == "json" else None

    return JsonDecoderFactory()


def _one_line(err: BaseException) -> str:
    return " ".join(f"{type(err).__name__}: {err}".split())


class Recording:
    """An exoframe MCAP recording, checked on opening.

    Args:
        path: the ``run.mcap`` file.

    Raises:
        RecordingError: missing, not MCAP, corrupt, a newer format version, or truncated with nothing
            readable.
    """

    def __init__(self, path: str | Path) -> None:
        from mcap.reader import make_reader

        self.path = Path(path)
        p = self.path
        if not p.is_file():
            raise RecordingError(f"{p}: no such recording")
        size = p.stat().st_size
        with open(p, "rb") as f:
            head = f.read(len(MAGIC))
            f.seek(max(0, size - len(MAGIC)))
            tail = f.read(len(MAGIC))
        if head != MAGIC:
            raise RecordingError(f"{p}: not an MCAP file (bad magic)")
        #: the :class:`~exoframe.recording.recover.Scan` of a cut-off file (None: the file is whole)
        self.truncated = None
        #: the file the readers open: the recording, or the clean copy of a cut-off one's readable part
        self.readable_path = p
        if size < 2 * len(MAGIC) or tail != MAGIC:
            self._recover_readable_part()
        try:
            with open(self.readable_path, "rb") as f:
                reader = make_reader(f, validate_crcs=True)
                self.summary = reader.get_summary()
                meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
                self.attachment_names = [a.name for a in reader.iter_attachments()]
        except Exception as err:
            raise RecordingError(f"{p}: corrupt MCAP recording: {_one_line(err)}") from err
        if self.summary is None or C.SESSION_METADATA not in meta:
            raise RecordingError(f"{p}: not an exoframe recording (no {C.SESSION_METADATA!r} metadata)")
        md = meta[C.SESSION_METADATA]
        try:
            version = int(md.get("format_version", ""))
            self.session = json.loads(md["session"])
        except (KeyError, ValueError) as err:
            raise RecordingError(f"{p}: unreadable {C.SESSION_METADATA!r} metadata: {_one_line(err)}") from err
        if version > C.FORMAT_VERSION:
            raise RecordingError(f"{p}: recording format version {version} is newer than this exoframe reads "
                                 f"(up to {C.FORMAT_VERSION}); upgrade exoframe to read it")
        self.format_version = version

    def _recover_readable_part(self) -> None:
        import tempfile

        from exoframe.recording.recover import recover

        self._tmp = tempfile.TemporaryDirectory(prefix="exoframe-recovered-")
        copy = Path(self._tmp.name) / self.path.name
        try:
            self.truncated = recover(self.path, copy)
        except Exception as err:
            raise RecordingError(f"{self.path}: truncated MCAP recording, and its readable part could not be "
                                 f"read: {_one_line(err)}") from err
        if not self.truncated.messages:
            raise RecordingError(f"{self.path}: truncated MCAP recording with no whole message "
                                 f"({self.truncated.kept_bytes} of {self.truncated.file_bytes} bytes readable)")
        self.readable_path = copy

    @property
    def note(self) -> str | None:
        """One line on what was cut from a truncated file (None for a whole one)."""
        return f"{self.path}: {self.truncated.describe()}" if self.truncated is not None else None

    # -----------------------------------------------------------------------------------------------
    def messages(self, topics=None):
        """``(topic, log_time_ns, publish_time_ns, decoded)`` in log-time order (protobuf and json decoded)."""
        from mcap.reader import make_reader
        from mcap_protobuf.decoder import DecoderFactory

        try:
            with open(self.readable_path, "rb") as f:
                reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory(), _json_factory()])
                for _, ch, msg, dec in reader.iter_decoded_messages(topics=topics):
                    yield ch.topic, msg.log_time, msg.publish_time, dec
        except RecordingError:
            raise
        except Exception as err:
            raise RecordingError(f"{self.path}: corrupt MCAP recording: {_one_line(err)}") from err

    def verify(self) -> int:
        """Read every message once (every chunk's CRC checked); returns the message count."""
        from mcap.reader import make_reader

        n = 0
        try:
            with open(self.readable_path, "rb") as f:
                for _ in make_reader(f, validate_crcs=True).iter_messages():
                    n += 1
        except Exception as err:
            raise RecordingError(f"{self.path}: corrupt MCAP recording: {_one_line(err)}") from err
        return n

    def attachment(self, name: str) -> bytes:
        """The bytes of one attachment (``profile.toml``, ``exo.urdf``, ``slave.urdf``)."""
        from mcap.reader import make_reader

        with open(self.readable_path, "rb") as f:
            for a in make_reader(f).iter_attachments():
                if a.name == name:
                    return a.data
        raise RecordingError(f"{self.path}: no attachment {name!r} (has: {', '.join(self.attachment_names)})")

    def info(self) -> dict:
        """Duration, channels (schema, encoding, message count), plugins and faults (every chunk checked)."""
        self.verify()
        s = self.summary
        counts = s.statistics.channel_message_counts if s.statistics else {}
        chans = {c.topic: {"schema": s.schemas[c.schema_id].name if c.schema_id in s.schemas else None,
                           "encoding": c.message_encoding, "messages": int(counts.get(c.id, 0))}
                 for c in s.channels.values()}
        st = s.statistics
        t0, t1 = (st.message_start_time, st.message_end_time) if st else (0, 0)
        faults = [{"t_s": t * 1e-9, "name": d.name, "message": d.message}
                  for _, t, _, d in self.messages([C.FAULTS])]
        ticks = max((chans.get(tp, {}).get("messages", 0) for tp in (C.TIMING,)), default=0)
        return {"file": str(self.path), "format_version": self.format_version,
                "duration_s": (t1 - t0) * 1e-9, "ticks": ticks, "rate_hz": self.session.get("rate_hz"),
                "clock": self.session.get("clock"), "profile": self.session.get("profile"),
                "plugins": {k: f"{v['name']} {v.get('version') or ''}".strip()
                            for k, v in self.session.get("plugins", {}).items()},
                "channels": dict(sorted(chans.items())), "attachments": self.attachment_names, "faults": faults,
                "truncated": None if self.truncated is None else {
                    "file_bytes": self.truncated.file_bytes, "kept_bytes": self.truncated.kept_bytes,
                    "cut_bytes": self.truncated.cut_bytes, "messages": len(self.truncated.messages),
                    "last_message_s": self.truncated.last_message_s, "reason": self.truncated.reason}}

    def trace_rows(self) -> tuple[list[str], np.ndarray]:
        """The trace's columns and rows rebuilt from the messages (``q_d`` as q_h + dq_ff, to rounding)."""
        from exoframe.recording.model_check import check_model_joints, missing_in_message
        from exoframe.runtime.trace import trace_columns

        check_model_joints(self)
        sess = self.session
        exo, slave = sess.get("exo_joints"), sess.get("slave_joints")
        cols = trace_columns(exo, slave)
        ix = {c: i for i, c in enumerate(cols)}
        per = defaultdict(list)
        for topic, t, _, dec in self.messages([C.EXO_JOINT_STATES, C.SLAVE_JOINT_STATES, C.TF, C.SLAVE_WRENCH,
                                               C.MASTER_FEEDBACK, C.SLAVE_STATUS, C.TIMING,
                                               C.SLAVE_JOINT_COMMAND, C.PASSIVITY]):
            per[topic].append((t, dec))
        n = len(per[C.TIMING])
        rows = np.full((n, len(cols)), np.nan)
        for k, (t, d) in enumerate(per[C.TIMING]):
            r = rows[k]
            r[0] = t * 1e-9
            r[ix["compute_us"]], r[ix["late_us"]] = _num(d["compute_us"]), _num(d["lateness_us"])
            r[ix["fault"]] = float(d["fault"])
        for k, (_, d) in enumerate(per[C.TF][:n]):
            for tr in d.transforms:
                prefix = {"exo_ee": "ee_h_", "slave_ee": "ee_r_", "target": "target_"}.get(tr.child_frame_id)
                if prefix is not None:
                    i = ix[prefix + "x"]
                    rows[k, i: i + 7] = (tr.translation.x, tr.translation.y, tr.translation.z, tr.rotation.x,
                                         tr.rotation.y, tr.rotation.z, tr.rotation.w)
        if exo is not None:
            passive = sess.get("passive_joints") or []
            for k, (_, d) in enumerate(per[C.EXO_JOINT_STATES][:n]):
                js = {j.name: j for j in d.joints}
                for name in (*exo, *passive):
                    if name not in js:
                        raise missing_in_message(self, name, C.EXO_JOINT_STATES)
                for name in exo:
                    rows[k, ix[f"q_h_{name}"]] = js[name].position
                    rows[k, ix[f"dq_h_{name}"]] = js[name].velocity
                    rows[k, ix[f"tau_h_{name}"]] = js[name].effort
                for name in passive:
                    rows[k, ix[f"passive_{name}"]] = js[name].position
                rows[k, ix["arm_upper_m"]] = js[C.ARM_LENGTH_JOINTS[0]].position
                rows[k, ix["arm_fore_m"]] = js[C.ARM_LENGTH_JOINTS[1]].position
            for k, (_, d) in enumerate(per[C.MASTER_FEEDBACK][:n]):
                r = rows[k]
                i = ix["fb_f_x"]
                r[i: i + 6] = [_num(d[g][a]) for g in ("force", "torque") for a in "xyz"]
                i = ix["f_ref_x"]
                r[i: i + 3] = [_num(d["f_ref"][a]) for a in "xyz"]
                r[ix["alpha"]], r[ix["feedback_ok"]] = _num(d["alpha"]), float(d["feedback_ok"])
                for j, name in enumerate(exo):
                    r[ix[f"q_d_{name}"]] = r[ix[f"q_h_{name}"]] + _num(d["dq_ff_rad"][j])
        if slave is not None:
            for k, (_, d) in enumerate(per[C.SLAVE_JOINT_STATES][:n]):
                for j, js in enumerate(d.joints):
                    rows[k, ix[f"q_r_{slave[j]}"]] = js.position
                    rows[k, ix[f"dq_r_{slave[j]}"]] = js.velocity
            for k, (_, d) in enumerate(per[C.SLAVE_JOINT_COMMAND][:n]):  # absent before the dataset export
                for j, js in enumerate(d.joints):
                    rows[k, ix[f"q_c_{slave[j]}"]] = js.position
                    rows[k, ix[f"dq_c_{slave[j]}"]] = js.velocity
            for k, (_, d) in enumerate(per[C.SLAVE_WRENCH][:n]):
                i = ix["f_x"]
                rows[k, i: i + 6] = [_num(d[g][a]) for g in ("force", "torque") for a in "xyz"]
            for k, (_, d) in enumerate(per[C.SLAVE_STATUS][:n]):
                rows[k, ix["engaged"]], rows[k, ix["ik_reached"]] = float(d["engaged"]), float(d["ik_reached"])
                rows[k, ix["ik_residual_m"]] = _num(d["ik_residual_m"])
                rows[k, ix["sample_t_s"]] = _num(d.get("sample_t_s"))
        for k, (_, d) in enumerate(per[C.PASSIVITY][:n]):  # absent in a recording made before the layer
            for side, last in (("master", "sigma"), ("slave", "beta")):
                if d.get(side) and f"pas_{side[0]}_e_in_j" in ix:
                    i = ix[f"pas_{side[0]}_e_in_j"]
                    rows[k, i: i + 4] = [_num(d[side][a]) for a in ("e_in_j", "e_out_j", "w_j", last)]
        return cols, rows

    def export_csv(self, path: str | Path) -> Path:
        """Write the trace's columns (``trace.csv``'s header and ``%.9g`` numbers) rebuilt from the recording."""
        from exoframe.runtime.trace import CSV_FMT

        cols, rows = self.trace_rows()
        path = Path(path)
        np.savetxt(path, rows, delimiter=",", header=",".join(cols), comments="", fmt=CSV_FMT)
        return path


def _num(x) -> float:
    return math.nan if x is None else float(x)
