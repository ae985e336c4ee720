"""The MCAP sink of the trace: every block of rows the :class:`~exoframe.runtime.trace.TraceWriter` writes is
copied into a preallocated ring here, and a writer thread turns the rows into MCAP messages off the tick.

* **Off the tick**: :meth:`McapRecorder.write_block` (called after the tick's timed part, once per block) is a
  copy into the ring and a queue put; the messages are built and written (by the foxglove SDK's MCAP writer,
  chunked, lz4-compressed, with CRCs) in the thread, which gives the interpreter lock back after every row so
  the tick never waits for more than one row's serialisation.
* **Crash-safe**: the writer finishes a chunk and flushes the file (:meth:`foxglove.mcap.MCAPWriter.flush`)
  before the unflushed part spans :data:`FLUSH_PERIOD_S` of session time, so a killed run leaves a file the
  ``mcap`` reader reads up to the last flush.
* **Memory bounded**: the ring holds :data:`RING_BLOCKS` blocks; if the thread falls that far behind, further
  blocks are dropped and counted (``dropped_blocks``, and an ``/events`` warning) rather than the tick waiting
  or memory growing. The SDK's chunk buffer holds one flush period.
"""

from __future__ import annotations

import json
import math
import queue
import threading
import time
from pathlib import Path

import foxglove
import numpy as np
from foxglove.messages import (
    FrameTransform,
    FrameTransforms,
    JointState,
    JointStates,
    Log,
    LogLevel,
    Quaternion,
    Timestamp,
    Vector3,
)

from exoframe.recording import channels as C

#: blocks the ring holds (at 10 rows a block and 500 Hz: 2.6 s of backlog)
RING_BLOCKS = 128
#: the longest span of session time the file may hold unflushed, s
FLUSH_PERIOD_S = 0.1
#: ``time.sleep(0)`` gives the interpreter lock back: the writer calls it after each row, so the tick waits for
#: one row's serialisation at most, never for a block's
_yield = time.sleep


def _ns(t_s: float) -> int:
    return int(round(t_s * 1e9))


def _json_num(x: float) -> str:
    return repr(x) if math.isfinite(x) else "null"


def _fmt(template: str, vals: list) -> bytes:
    """``template % vals`` with ``%r`` numbers; a non-finite value (JSON has none) becomes null."""
    s = sum(vals)
    if s - s == 0.0:  # all finite (a NaN or an inf anywhere makes this NaN)
        return (template % tuple(vals)).encode()
    return (template.replace("%r", "%s") % tuple(_json_num(v) for v in vals)).encode()


def _stamp(t_ns: int) -> str:
    sec, nsec = divmod(t_ns, 1_000_000_000)
    return '{"sec":%d,"nsec":%d}' % (sec, nsec)


class McapRecorder:
    """Writes the rows of one run's trace to ``path`` (``DIR/run.mcap``) as the channels of
    :mod:`exoframe.recording.channels`.

    Args:
        path: the MCAP file to create (overwritten).
        index: the trace's column index (:attr:`TraceWriter.index`).
        block_rows: rows per block the trace hands over.
        session: the JSON-ready session description (``/session`` and the ``exoframe.session`` metadata).
        attachments: ``{name: (media type, bytes)}`` stored in the file (profile, URDFs).
        exo_joints: the exo's actuated joint names (None: no master station in this run).
        passive_joints: the exo's passive joint names.
        slave_joints: the slave's joint names (None: no slave station).
        fault_logs: the stations' :class:`~exoframe.safety.faults.FaultLog` objects, written to ``/faults``.
        events: the master station's event list (``(t_s, kind, ...)`` tuples), written to ``/events``.
    """

    def __init__(self, path: str | Path, index: dict, block_rows: int, session: dict, attachments: dict,
                 exo_joints=None, passive_joints=(), slave_joints=None, fault_logs=(), events=None) -> None:
        from foxglove.channels import FrameTransformsChannel, JointStatesChannel, LogChannel
        from foxglove.mcap import MCAPCompression, MCAPWriteOptions

        self.path = Path(path)
        self._ctx = foxglove.Context()
        opts = MCAPWriteOptions(compression=MCAPCompression.Lz4, profile=C.PROFILE, chunk_size=None,
                                compression_threads=0)
        self._mcap = foxglove.open_mcap(self.path, allow_overwrite=True, context=self._ctx, writer_options=opts)
        ctx = self._ctx
        self.has_master, self.has_slave = exo_joints is not None, slave_joints is not None
        self._ch = {C.TF: FrameTransformsChannel(C.TF, context=ctx), C.FAULTS: LogChannel(C.FAULTS, context=ctx),
                    C.EVENTS: LogChannel(C.EVENTS, context=ctx), C.TIMING: self._json_channel(C.TIMING),
                    C.SESSION: self._json_channel(C.SESSION)}
        if self.has_master:
            self._ch[C.EXO_JOINT_STATES] = JointStatesChannel(C.EXO_JOINT_STATES, context=ctx)
            self._ch[C.MASTER_FEEDBACK] = self._json_channel(C.MASTER_FEEDBACK)
        if self.has_slave:
            self._ch[C.SLAVE_JOINT_STATES] = JointStatesChannel(C.SLAVE_JOINT_STATES, context=ctx)
            self._ch[C.SLAVE_WRENCH] = self._json_channel(C.SLAVE_WRENCH)
            self._ch[C.SLAVE_STATUS] = self._json_channel(C.SLAVE_STATUS)
        self._ix = index
        self._exo_joints, self._passive, self._slave_joints = exo_joints, tuple(passive_joints), slave_joints
        self._templates()
        self._session, self._attachments = session, attachments
        self._fault_logs, self._events = tuple(fault_logs), events
        self._logged_faults = [0] * len(self._fault_logs)
        self._logged_events = 0
        ncol = len(index)
        self._ring = np.zeros((RING_BLOCKS, max(1, int(block_rows)), ncol))
        self._counts = [0] * RING_BLOCKS
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._put = 0  # blocks handed over (tick thread)
        self._done = 0  # blocks written (writer thread)
        self.dropped_blocks = 0
        self.messages = 0
        self._t_flushed = None
        self._t_last = 0.0
        self._block_span_s = 0.0
        self._started = False
        self._closed = False
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="exoframe-mcap", daemon=True)
        self._thread.start()

    def _json_channel(self, topic: str):
        name, _ = C.JSON_SCHEMAS[topic]
        return foxglove.Channel(topic, schema=foxglove.Schema(name=name, encoding="jsonschema",
                                                               data=C.schema_bytes(topic)),
                                message_encoding="json", context=self._ctx)

    # the tick thread ---------------------------------------------------------------------------------
    def write_block(self, rows: np.ndarray) -> None:
        """Copy a block of trace rows into the ring and wake the writer (no waiting; a full ring drops it)."""
        if self._put - self._done >= RING_BLOCKS:
            self.dropped_blocks += 1
            return
        slot = self._put % RING_BLOCKS
        k = rows.shape[0]
        self._ring[slot, :k] = rows
        self._counts[slot] = k
        self._put += 1
        self._queue.put(slot)

    def close(self, timeout_s: float = 30.0) -> None:
        """Write what is queued, the last faults and events, and finish the file (its summary and footer).

        A recorder that failed never fails the run's other outputs: the error stays in :attr:`error` (the
        session's summary reports it)."""
        if self._closed:
            return
        self._closed = True
        self._queue.put(None)
        self._thread.join(timeout_s)

    # the writer thread -------------------------------------------------------------------------------
    def _run(self) -> None:
        try:
            while True:
                slot = self._queue.get()
                if slot is None:
                    break
                rows = self._ring[slot, : self._counts[slot]]
                if not self._started:
                    self._start(float(rows[0, 0]))
                for row in rows:
                    self._write_row(row.tolist())
                    _yield(0)
                self._done += 1
                self._log_new(self._t_last)
                if rows.shape[0] > 1:
                    self._block_span_s = float(rows[-1, 0] - rows[0, 0]) * rows.shape[0] / (rows.shape[0] - 1)
                # flush before the unflushed span could pass FLUSH_PERIOD_S with the next block
                if self._t_last - self._t_flushed + self._block_span_s >= FLUSH_PERIOD_S - 1e-9:
                    self._mcap.flush()
                    self._t_flushed = self._t_last
        except BaseException as err:  # recorded and raised by close(): the run itself goes on
            self.error = err
            while self._queue.get() is not None:  # drain so the tick thread's puts never pile up
                pass
            return
        finally:
            if self.error is None or self._started:
                try:
                    if not self._started:
                        self._start(0.0)
                    self._log_new(self._t_last, final=True)
                    self._mcap.close()
                except BaseException as err:
                    self.error = self.error or err

    def _start(self, t0_s: float) -> None:
        self._started = True
        self._t_flushed = t0_s
        t0 = _ns(t0_s)
        meta = {"format_version": str(C.FORMAT_VERSION), "session": json.dumps(self._session)}
        self._mcap.write_metadata(C.SESSION_METADATA, meta)
        for name, (media, data) in self._attachments.items():
            self._mcap.attach(log_time=t0, create_time=time.time_ns(), name=name, media_type=media, data=data)
        self._ch[C.SESSION].log(json.dumps({"timestamp": {"sec": t0 // 10**9, "nsec": t0 % 10**9},
                                            **self._session}).encode(), log_time=t0)
        self._log(C.EVENTS, t0_s, 2, "session", f"recording started (format {C.FORMAT_VERSION})")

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
            self._i_eer, self._i_tgt, self._i_w = ix["ee_r_x"], ix["target_x"], ix["f_x"]
            self._i_reached, self._i_resid, self._i_eng = ix["ik_reached"], ix["ik_residual_m"], ix["engaged"]
            self._i_sample_t = ix["sample_t_s"]
            self._t_wrench = ('{"timestamp":%s,"frame_id":"slave_base","force":{"x":%r,"y":%r,"z":%r},'
                              '"torque":{"x":%r,"y":%r,"z":%r}}')
            self._t_status = '{"timestamp":%s,"engaged":%s,"ik_reached":%s,"ik_residual_m":%r,"sample_t_s":%r}'
        self._t_timing = '{"timestamp":%s,"compute_us":%r,"lateness_us":%r,"fault":%s}'
        self._i_compute, self._i_late, self._i_fault = ix["compute_us"], ix["late_us"], ix["fault"]

    def _write_row(self, r: list) -> None:
        t_s = r[0]
        t = _ns(t_s)
        ts = _stamp(t)
        sec, nsec = divmod(t, 1_000_000_000)
        stamp = Timestamp(sec=sec, nsec=nsec)
        tf = []
        ch = self._ch
        if self.has_master:
            q, dq, tau = self._i_qh, self._i_dqh, self._i_tau
            joints = [JointState(name=name, position=r[q + j], velocity=r[dq + j], effort=r[tau + j])
                      for j, name in enumerate(self._exo_joints)]
            p = self._i_pas
            joints += [JointState(name=name, position=r[p + j]) for j, name in enumerate(self._passive)]
            a = self._i_arm
            joints += [JointState(name=C.ARM_LENGTH_JOINTS[0], position=r[a]),
                       JointState(name=C.ARM_LENGTH_JOINTS[1], position=r[a + 1])]
            ch[C.EXO_JOINT_STATES].log(JointStates(timestamp=stamp, joints=joints), log_time=t)
            e = self._i_eeh
            tf.append(_identity(stamp, "world", "exo_base"))
            tf.append(FrameTransform(timestamp=stamp, parent_frame_id="exo_base", child_frame_id="exo_ee",
                                     translation=Vector3(x=r[e], y=r[e + 1], z=r[e + 2]),
                                     rotation=Quaternion(x=r[e + 3], y=r[e + 4], z=r[e + 5], w=r[e + 6])))
            fb, fr, qd = self._i_fb, self._i_fref, self._i_qd
            dq_ff = [r[qd + j] - r[q + j] for j in range(len(self._exo_joints))]
            vals = r[fb: fb + 6] + r[fr: fr + 3] + [r[self._i_alpha]]
            body = _fmt(self._t_fb.replace("%s", ts, 1).replace('"feedback_ok":%s',
                                                                  '"feedback_ok":' + _bool(r[self._i_fbok])),
                        vals + dq_ff)
            ch[C.MASTER_FEEDBACK].log(body, log_time=t)
        if self.has_slave:
            q, dq = self._i_qr, self._i_dqr
            joints = [JointState(name=name, position=r[q + j], velocity=r[dq + j])
                      for j, name in enumerate(self._slave_joints)]
            ch[C.SLAVE_JOINT_STATES].log(JointStates(timestamp=stamp, joints=joints), log_time=t)
            tf.append(_identity(stamp, "world", "slave_base"))
            for first, child in ((self._i_eer, "slave_ee"), (self._i_tgt, "target")):
                e = first
                tf.append(FrameTransform(timestamp=stamp, parent_frame_id="slave_base", child_frame_id=child,
                                         translation=Vector3(x=r[e], y=r[e + 1], z=r[e + 2]),
                                         rotation=Quaternion(x=r[e + 3], y=r[e + 4], z=r[e + 5], w=r[e + 6])))
            w = self._i_w
            ch[C.SLAVE_WRENCH].log(_fmt(self._t_wrench.replace("%s", ts, 1), r[w: w + 6]), log_time=t)
            st = (self._t_status.replace("%s", ts, 1).replace("%s", _bool(r[self._i_eng]), 1)
                  .replace("%s", _bool(r[self._i_reached]), 1))
            ch[C.SLAVE_STATUS].log(_fmt(st, [r[self._i_resid], r[self._i_sample_t]]), log_time=t)
        ch[C.TF].log(FrameTransforms(transforms=tf), log_time=t)
        tm = self._t_timing.replace("%s", ts, 1).replace("%s", _bool(r[self._i_fault]), 1)
        ch[C.TIMING].log(_fmt(tm, [r[self._i_compute], r[self._i_late]]), log_time=t)
        self.messages += 3 + 3 * self.has_slave + 2 * self.has_master
        self._t_last = t_s

    def _log(self, topic: str, t_s: float, level: int, name: str, message: str) -> None:
        t = _ns(t_s) if math.isfinite(t_s) else _ns(self._t_last)
        sec, nsec = divmod(t, 1_000_000_000)
        lv = {2: LogLevel.Info, 3: LogLevel.Warning, 4: LogLevel.Error}[level]
        self._ch[topic].log(Log(timestamp=Timestamp(sec=sec, nsec=nsec), level=lv, message=message, name=name, file="",
                                line=0), log_time=t)

    def _log_new(self, t_now_s: float, final: bool = False) -> None:
        """Faults and events recorded since the last call (``/faults``, ``/events``)."""
        for k, log in enumerate(self._fault_logs):
            if len(log) > self._logged_faults[k]:
                entries = log.entries
                for f in entries[self._logged_faults[k]:]:
                    level = 2 if f.code == "reset" else 4
                    self._log(C.FAULTS, f.t_s, level, f"{f.station}:{f.source}", f"{f.code}: {f.message}")
                self._logged_faults[k] = len(entries)
        ev = self._events
        if ev is not None and len(ev) > self._logged_events:
            for e in list(ev[self._logged_events:]):
                self._log(C.EVENTS, e[0], 2, str(e[1]), " ".join(str(x) for x in e[2:]))
            self._logged_events = len(ev)
        if final:
            n = sum(self._logged_faults)
            self._log(C.FAULTS, t_now_s, 4 if n else 2, "session", f"run ended; {n} fault and reset records")
            msg = "recording ended"
            if self.dropped_blocks:
                msg += f"; {self.dropped_blocks} blocks dropped (the writer fell behind)"
            self._log(C.EVENTS, t_now_s, 3 if self.dropped_blocks else 2, "session", msg)


def _bool(x: float) -> str:
    return "true" if x > 0.5 else "false"


def _identity(stamp, parent: str, child: str):
    return FrameTransform(timestamp=stamp, parent_frame_id=parent, child_frame_id=child,
                          translation=Vector3(x=0.0, y=0.0, z=0.0), rotation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))
