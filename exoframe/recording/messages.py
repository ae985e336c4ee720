"""The MCAP serialisation of the trace's rows, run by the writer process (:mod:`exoframe.recording.writer_process`),
never in the loop's process: foxglove messages built from each float64 row and written by the foxglove SDK's
MCAP writer (chunked, lz4-compressed, with CRCs)."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import foxglove
from foxglove.messages import FrameTransforms, JointStates, Log, LogLevel, Timestamp

from exoframe.recording import channels as C
from exoframe.recording.protobuf_wire import FrameTransformsWire, JointStatesWire, timestamp
from exoframe.view.scene import EXO_BASE_IN_VIEW_M as _EXO_BASE_M


def _ns(t_s: float) -> int:
    return int(round(t_s * 1e9))


#: the JSON channels' numbers: 17 significant digits, which read back as the exact double (``repr``'s shortest
#: such string took 20 µs of a row's 70 in the writer process, this 13 µs; 9 digits, 6.5 µs, lost the last bits
#: of values the trace holds exactly, e.g. ``compute_us``)
JSON_NUM = "%.17g"


def _json_num(x: float) -> str:
    return JSON_NUM % x if math.isfinite(x) else "null"


def _fmt(template: str, vals: list) -> bytes:
    """``template % vals`` with :data:`JSON_NUM` numbers; a non-finite value (JSON has none) becomes null."""
    s = sum(vals)
    if s - s == 0.0:  # all finite (a NaN or an inf anywhere makes this NaN)
        return (template % tuple(vals)).encode()
    return (template.replace(JSON_NUM, "%s") % tuple(_json_num(v) for v in vals)).encode()


def _stamp(t_ns: int) -> str:
    sec, nsec = divmod(t_ns, 1_000_000_000)
    return '{"sec":%d,"nsec":%d}' % (sec, nsec)


class McapMessageWriter:
    """Writes rows of one run's trace to ``path`` as the channels of :mod:`exoframe.recording.channels`.

    Args:
        path: the MCAP file to create (overwritten).
        index: the trace's column index (:attr:`TraceWriter.index`).
        session: the JSON-ready session description (``/session`` and the ``exoframe.session`` metadata).
        attachments: ``{name: (media type, bytes)}`` stored in the file (profile, URDFs).
        exo_joints: the exo's actuated joint names (None: no master station in this run).
        passive_joints: the exo's passive joint names.
        slave_joints: the slave's joint names (None: no slave station).
        slave_urdf: the slave's URDF file, for the 3-D scene's robot (None: not drawn).
    """

    def __init__(self, path: str | Path, index: dict, session: dict, attachments: dict,
                 exo_joints=None, passive_joints=(), slave_joints=None, slave_urdf=None) -> None:
        from foxglove.channels import LogChannel
        from foxglove.mcap import MCAPCompression, MCAPWriteOptions

        self.path = Path(path)
        self._ctx = foxglove.Context()
        opts = MCAPWriteOptions(compression=MCAPCompression.Lz4, profile=C.PROFILE, chunk_size=None,
                                compression_threads=0)
        self._mcap = foxglove.open_mcap(self.path, allow_overwrite=True, context=self._ctx, writer_options=opts)
        ctx = self._ctx
        self.has_master, self.has_slave = exo_joints is not None, slave_joints is not None
        self._ch = {C.TF: self._proto_channel(C.TF, FrameTransforms), C.FAULTS: LogChannel(C.FAULTS, context=ctx),
                    C.EVENTS: LogChannel(C.EVENTS, context=ctx), C.TIMING: self._json_channel(C.TIMING),
                    C.SESSION: self._json_channel(C.SESSION), C.EPISODE: LogChannel(C.EPISODE, context=ctx),
                    C.PASSIVITY: self._json_channel(C.PASSIVITY)}
        if self.has_master:
            self._ch[C.EXO_JOINT_STATES] = self._proto_channel(C.EXO_JOINT_STATES, JointStates)
            self._ch[C.MASTER_FEEDBACK] = self._json_channel(C.MASTER_FEEDBACK)
        if self.has_slave:
            self._ch[C.SLAVE_JOINT_STATES] = self._proto_channel(C.SLAVE_JOINT_STATES, JointStates)
            self._ch[C.SLAVE_JOINT_COMMAND] = self._proto_channel(C.SLAVE_JOINT_COMMAND, JointStates)
            self._ch[C.SLAVE_WRENCH] = self._json_channel(C.SLAVE_WRENCH)
            self._ch[C.SLAVE_STATUS] = self._json_channel(C.SLAVE_STATUS)
        # the per-row messages go to the SDK's channel core as bytes: its Python ``log`` wrapper's type checks
        # were 22 µs of a row's 64 µs (9 messages a row)
        self._raw = {topic: _raw_log(c) for topic, c in self._ch.items()}
        self._ix = index
        self._exo_joints, self._passive, self._slave_joints = exo_joints, tuple(passive_joints), slave_joints
        self._templates()
        from exoframe.recording.scene_messages import RecordedScene  # both robots and the wrench arrow

        self._scene = RecordedScene(ctx, index, exo_joints, passive_joints, slave_joints, slave_urdf)
        self._last_row = None
        self._session, self._attachments = session, attachments
        self.messages = 0
        self.faults = 0  # fault and reset records written to /faults
        self.started = False
        self.t_last = 0.0

    def _proto_channel(self, topic: str, message_class):
        """A channel of ``message_class``'s foxglove schema whose messages are protobuf bytes
        (:mod:`exoframe.recording.protobuf_wire`)."""
        return foxglove.Channel(topic, schema=message_class.get_schema(), message_encoding="protobuf",
                                context=self._ctx)

    def _json_channel(self, topic: str):
        name, _ = C.JSON_SCHEMAS[topic]
        return foxglove.Channel(topic, schema=foxglove.Schema(name=name, encoding="jsonschema",
                                                               data=C.schema_bytes(topic)),
                                message_encoding="json", context=self._ctx)


    def start(self, t0_s: float) -> None:
        """Write the session metadata, the attachments and ``/session`` at the first row's time ``t0_s``."""
        self.started = True
        t0 = _ns(t0_s)
        meta = {"format_version": str(C.FORMAT_VERSION), "session": json.dumps(self._session)}
        self._mcap.write_metadata(C.SESSION_METADATA, meta)
        for name, (media, data) in self._attachments.items():
            self._mcap.attach(log_time=t0, create_time=time.time_ns(), name=name, media_type=media, data=data)
        self._ch[C.SESSION].log(json.dumps({"timestamp": {"sec": t0 // 10**9, "nsec": t0 % 10**9},
                                            **self._session}).encode(), log_time=t0)
        self.log(C.EVENTS, t0_s, 2, "session", f"recording started (format {C.FORMAT_VERSION})")

    def _templates(self) -> None:
        ix = self._ix
        self._t_fb = self._t_status = self._t_wrench = None
        if self.has_master:
            n = len(self._exo_joints)
            j0 = self._exo_joints[0]
            self._i_qh, self._i_dqh, self._i_tau = ix[f"q_h_{j0}"], ix[f"dq_h_{j0}"], ix[f"tau_h_{j0}"]
            self._i_pas = ix[f"passive_{self._passive[0]}"]
            self._i_arm = ix["arm_upper_m"]
            self._i_eeh, self._i_fb, self._i_fref = ix["ee_h_x"], ix["fb_f_x"], ix["f_ref_x"]
            self._i_qd, self._i_alpha, self._i_fbok = ix[f"q_d_{self._exo_joints[0]}"], ix["alpha"], ix["feedback_ok"]
            self._t_fb = ('{"timestamp":%s,"frame_id":"exo_base","force":{"x":%r,"y":%r,"z":%r},'
                          '"torque":{"x":%r,"y":%r,"z":%r},"f_ref":{"x":%r,"y":%r,"z":%r},"alpha":%r,'
                          '"feedback_ok":%s,"dq_ff_rad":[' + ",".join(["%r"] * n) + "]}")
        if self.has_slave:
            self._i_qr, self._i_dqr = ix[f"q_r_{self._slave_joints[0]}"], ix[f"dq_r_{self._slave_joints[0]}"]
            self._i_qc, self._i_dqc = ix[f"q_c_{self._slave_joints[0]}"], ix[f"dq_c_{self._slave_joints[0]}"]
            self._i_eer, self._i_tgt, self._i_w = ix["ee_r_x"], ix["target_x"], ix["f_x"]
            self._i_reached, self._i_resid, self._i_eng = ix["ik_reached"], ix["ik_residual_m"], ix["engaged"]
            self._i_sample_t = ix["sample_t_s"]
            self._t_wrench = ('{"timestamp":%s,"frame_id":"slave_base","force":{"x":%r,"y":%r,"z":%r},'
                              '"torque":{"x":%r,"y":%r,"z":%r}}')
            self._t_status = '{"timestamp":%s,"engaged":%s,"ik_reached":%s,"ik_residual_m":%r,"sample_t_s":%r}'
        self._wire_templates()
        self._t_timing = '{"timestamp":%s,"compute_us":%r,"lateness_us":%r,"fault":%s}'
        self._i_pas_m = ix["pas_m_e_in_j"] if self.has_master else None
        self._i_pas_s = ix["pas_s_e_in_j"] if self.has_slave else None
        self._t_pas = ('{"timestamp":%s,"master":'
                       + ('{"e_in_j":%r,"e_out_j":%r,"w_j":%r,"sigma":%r}' if self.has_master else "null")
                       + ',"slave":' + ('{"e_in_j":%r,"e_out_j":%r,"w_j":%r,"beta":%r}' if self.has_slave else "null")
                       + "}")
        self._i_compute, self._i_late, self._i_fault = ix["compute_us"], ix["late_us"], ix["fault"]
        for name in ("_t_fb", "_t_wrench", "_t_status", "_t_timing", "_t_pas"):  # written with %r: readable
            if getattr(self, name) is not None:
                setattr(self, name, getattr(self, name).replace("%r", JSON_NUM))

    def _wire_templates(self) -> None:
        """The protobuf templates of the per-row joint states and frames (the names are the run's)."""
        pose = ("position",)
        tf_pairs = []
        if self.has_master:
            self._w_exo = JointStatesWire([(self._exo_joints, ("position", "velocity", "effort")),
                                           (self._passive, pose), (C.ARM_LENGTH_JOINTS, pose)])
            tf_pairs += [("world", "exo_base"), ("exo_base", "exo_ee")]
        if self.has_slave:
            self._w_slave = JointStatesWire([(self._slave_joints, ("position", "velocity"))])
            tf_pairs += [("world", "slave_base"), ("slave_base", "slave_ee"), ("slave_base", "target")]
        self._w_tf = FrameTransformsWire(tf_pairs)
        self._w_tf_scene = None  # with the robots' link frames, built at the first scene tick
        self._exo_base_pose = tuple(_EXO_BASE_M) + (0.0, 0.0, 0.0, 1.0)

    def write_row(self, r: list) -> None:
        """One trace row (a list of floats) as one message on every per-tick channel."""
        t_s = r[0]
        t = _ns(t_s)
        ts = _stamp(t)
        sec, nsec = divmod(t, 1_000_000_000)
        pb_stamp = timestamp(sec, nsec)
        poses = []
        ch = self._raw
        if self.has_master:
            q, dq, tau, p, a, n = self._i_qh, self._i_dqh, self._i_tau, self._i_pas, self._i_arm, len(self._exo_joints)
            ch[C.EXO_JOINT_STATES](self._w_exo.encode(pb_stamp, (
                r[q: q + n], r[dq: dq + n], r[tau: tau + n], r[p: p + len(self._passive)], r[a: a + 2])),
                t)
            e = self._i_eeh
            poses += [self._exo_base_pose, r[e: e + 7]]
            fb, fr, qd = self._i_fb, self._i_fref, self._i_qd
            dq_ff = [r[qd + j] - r[q + j] for j in range(n)]
            vals = r[fb: fb + 6] + r[fr: fr + 3] + [r[self._i_alpha]]
            body = _fmt(self._t_fb.replace("%s", ts, 1).replace('"feedback_ok":%s',
                                                                  '"feedback_ok":' + _bool(r[self._i_fbok])),
                        vals + dq_ff)
            ch[C.MASTER_FEEDBACK](body, t)
        if self.has_slave:
            q, dq, n = self._i_qr, self._i_dqr, len(self._slave_joints)
            ch[C.SLAVE_JOINT_STATES](self._w_slave.encode(pb_stamp, (r[q: q + n], r[dq: dq + n])), t)
            q, dq = self._i_qc, self._i_dqc
            ch[C.SLAVE_JOINT_COMMAND](self._w_slave.encode(pb_stamp, (r[q: q + n], r[dq: dq + n])),
                                          t)
            e, g = self._i_eer, self._i_tgt
            poses += [_IDENTITY_POSE, r[e: e + 7], r[g: g + 7]]
            w = self._i_w
            ch[C.SLAVE_WRENCH](_fmt(self._t_wrench.replace("%s", ts, 1), r[w: w + 6]), t)
            st = (self._t_status.replace("%s", ts, 1).replace("%s", _bool(r[self._i_eng]), 1)
                  .replace("%s", _bool(r[self._i_reached]), 1))
            ch[C.SLAVE_STATUS](_fmt(st, [r[self._i_resid], r[self._i_sample_t]]), t)
        wire = self._w_tf
        scene = self._scene.due(t_s)
        if scene:  # the robots' link frames, the wrench arrow and (when due) the robots themselves
            links = self._scene.link_transforms(r)
            pairs = self._w_tf.pairs + [(parent, child) for parent, child, _, _ in links]
            if self._w_tf_scene is None or self._w_tf_scene.pairs != pairs:
                self._w_tf_scene = FrameTransformsWire(pairs)
            wire = self._w_tf_scene
            poses += [(*xyz, *xyzw) for _, _, xyz, xyzw in links]
            n_robots = self._scene.robots_written
            self._scene.write(r, t, Timestamp(sec=sec, nsec=nsec))
            self.messages += (self._scene.wrench is not None) + self._scene.robots_written - n_robots
        self._last_row = r
        ch[C.TF](wire.encode(pb_stamp, poses), t)
        tm = self._t_timing.replace("%s", ts, 1).replace("%s", _bool(r[self._i_fault]), 1)
        ch[C.TIMING](_fmt(tm, [r[self._i_compute], r[self._i_late]]), t)
        pv = (r[self._i_pas_m: self._i_pas_m + 4] if self.has_master else []) + (
            r[self._i_pas_s: self._i_pas_s + 4] if self.has_slave else [])
        ch[C.PASSIVITY](_fmt(self._t_pas.replace("%s", ts, 1), pv), t)
        self.messages += 4 + 4 * self.has_slave + 2 * self.has_master
        self.t_last = t_s

    def log(self, topic: str, t_s: float, level: int, name: str, message: str) -> None:
        """A ``foxglove.Log`` on ``topic`` at session time ``t_s`` (not finite: the last row's); level 2/3/4:
        info/warning/error."""
        t = _ns(t_s) if math.isfinite(t_s) else _ns(self.t_last)
        sec, nsec = divmod(t, 1_000_000_000)
        lv = {2: LogLevel.Info, 3: LogLevel.Warning, 4: LogLevel.Error}[level]
        self._ch[topic].log(Log(timestamp=Timestamp(sec=sec, nsec=nsec), level=lv, message=message, name=name, file="",
                                line=0), log_time=t)
        self.faults += topic == C.FAULTS

    def flush(self) -> None:
        """Finish the open chunk and write it to the file."""
        self._mcap.flush()

    def close(self, dropped_blocks: int = 0) -> None:
        """The end records (``/faults``, ``/events``) and the file's summary and footer."""
        if not self.started:
            self.start(0.0)
        if self._scene.robots_written == 0 and self._last_row is not None:  # a run shorter than the meshes' load
            self._scene.write(self._last_row, _ns(self._last_row[0]), _stamp_obj(self._last_row[0]), final=True)
            self.messages += 1 + (self._scene.wrench is not None)
        if self._scene.error:
            self.log(C.EVENTS, self.t_last, 3, "scene", f"robots not drawn: {self._scene.error}")
        n = self.faults
        self.log(C.FAULTS, self.t_last, 4 if n else 2, "session", f"run ended; {n} fault and reset records")
        msg = "recording ended"
        if dropped_blocks:
            msg += f"; {dropped_blocks} blocks read back from the spill file (the writer fell behind)"
        self.log(C.EVENTS, self.t_last, 3 if dropped_blocks else 2, "session", msg)
        self._mcap.close()


def _raw_log(channel):
    """``log(bytes, log_time_ns)`` of ``channel``: its core's method where the SDK has one."""
    base = getattr(channel, "base", None)
    if base is not None and hasattr(base, "log"):
        return base.log
    return lambda data, log_time: channel.log(data, log_time=log_time)


def _bool(x: float) -> str:
    return "true" if x > 0.5 else "false"


def _stamp_obj(t_s: float):
    sec, nsec = divmod(_ns(t_s), 1_000_000_000)
    return Timestamp(sec=sec, nsec=nsec)


#: the slave's base in the world: the origin (the exo's base is placed beside it, as in the live view)
_IDENTITY_POSE = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
