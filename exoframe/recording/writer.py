"""The run's writer process, loop side: every block of rows the :class:`~exoframe.runtime.trace.TraceWriter`
records is copied (bytes only) into a shared-memory ring read by one writer process per run
(:mod:`exoframe.recording.writer_process`), which formats ``trace.csv`` and, unless ``--no-record``, builds the
foxglove messages of ``run.mcap``: the streamed trace and the MCAP log are one mechanism.

* **Off the loop's process**: :meth:`TraceWriterProcess.write_block` (called after the tick's timed part, once
  per block) is a copy into the ring and one small non-blocking write of the block's frame on the channel (a
  pipe, the child's standard input); no text is formatted in this process and nothing holds its interpreter lock.
* **Never blocks, never loses a row**: if the child is a whole ring behind (or the pipe is full), the block is
  not handed over and is counted (``dropped_blocks``: summary.json ``recording.dropped_blocks``, and an
  ``/events`` warning). Neither file lacks those rows: the child reads the rows it was not handed from the
  trace's spill file (the exact float64 rows, written before the ring) when the next block arrives, and at the
  end, so ``trace.csv`` and the MCAP's per-tick channels are complete and in order.
* **Out of the loop's way**: the child lowers its priority (:data:`WRITER_NICE`, ``SCHED_BATCH``) and wakes at
  most every :data:`BATCH_PERIOD_S` to take what arrived in one go, not once per block.
* **Crash-safe**: the child finishes a chunk and flushes the MCAP before the unflushed part spans
  :data:`FLUSH_PERIOD_S` of session time, and appends each block to ``trace.csv`` as whole lines. If the loop's
  process is killed, the child sees the channel's end, writes what it was handed (``trace.csv``: every row in
  the spill file), flushes and exits (no MCAP footer: a reader reports the cut-off recording as truncated).
* **Memory bounded**: the ring holds :data:`RING_BLOCKS` blocks; the SDK's chunk buffer one flush period.
"""

from __future__ import annotations

import json
import mmap
import os
import pickle
import select
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exoframe.recording import channels as C
from exoframe.runtime.placement import place_side_process
from exoframe.runtime.side_process import side_process_env

#: blocks the ring holds (a session's block is 50 ms of rows: 6.4 s of backlog at any rate)
RING_BLOCKS = 128
#: the longest span of session time the file may hold unflushed, s
FLUSH_PERIOD_S = 0.1
#: the writer process sleeps this long after each batch of frames, s: with 50 ms blocks it then takes about
#: one block per wake-up, 20 wake-ups a second beside the loop at any rate
BATCH_PERIOD_S = 0.05
#: the writer process's nice value (19: the lowest priority; it never preempts the loop)
WRITER_NICE = 19
#: the longest wait for the writer process to start (before the loop runs) and to finish (at close), s
START_TIMEOUT_S = 60.0
#: a frame on the channel: kind (1 byte), payload length (bytes)
FRAME = struct.Struct("<cI")
START, ATTACHMENT, BLOCK, LOG, END = b"S", b"A", b"B", b"L", b"E"
#: a block frame's payload: ring slot, rows, index of its first row in the trace
BLOCK_PAYLOAD = struct.Struct("<IIQ")
#: the end frame's payload: blocks dropped, rows in the trace
END_PAYLOAD = struct.Struct("<QQ")
#: the shared ring starts after a header whose first int64 is the child's count of blocks read
RING_OFFSET = 64
#: pipe writes up to this size are atomic (POSIX PIPE_BUF on Linux): a non-blocking frame is whole or not sent
_PIPE_BUF = 4096


def ring_bytes(ring_blocks: int, block_rows: int, columns: int) -> int:
    """The size of the shared ring file (header and float64 blocks), bytes."""
    return RING_OFFSET + 8 * ring_blocks * block_rows * columns


@dataclass
class McapSpec:
    """What the writer process needs to write a run's MCAP log (``DIR/run.mcap``) besides the rows.

    Args:
        path: the MCAP file to create (overwritten).
        session: the JSON-ready session description (``/session`` and the ``exoframe.session`` metadata).
        attachments: ``{name: (media type, bytes)}`` stored in the file (profile, URDFs).
        exo_joints: the exo's actuated joint names (None: no master station in this run).
        passive_joints: the exo's passive joint names.
        slave_joints: the slave's joint names (None: no slave station).
        fault_logs: the stations' :class:`~exoframe.safety.faults.FaultLog` objects, written to ``/faults``.
        events: the master station's event list (``(t_s, kind, ...)`` tuples), written to ``/events``.
        slave_urdf: the slave's URDF file, drawn in the 3-D scene (None: not drawn).
        markers: the episode loop's marker list (``(t_s, json_text)``), written to ``/episode``.
    """

    path: Path
    session: dict
    attachments: dict
    exo_joints: tuple | None = None
    passive_joints: tuple = ()
    slave_joints: tuple | None = None
    fault_logs: tuple = ()
    events: list | None = field(default=None, repr=False)
    slave_urdf: str | None = None
    markers: list | None = field(default=None, repr=False)


class TraceWriterProcess:
    """The writer process of one run's streamed trace: ``trace.csv`` always, ``run.mcap`` when ``mcap`` is given
    (the channels of :mod:`exoframe.recording.channels`).

    Args:
        csv_path: the ``trace.csv`` to append the rows to (its header already written).
        spill_fd: the trace's spill file (the exact float64 rows, in order), read by the child for the rows it
            was not handed.
        columns: the trace's column index (:attr:`TraceWriter.index`).
        block_rows: rows per block the trace hands over.
        row_format: one CSV line's ``%`` format (``%.9g`` per column).
        mcap: the MCAP log to write, or None (``--no-record``).
        lowered: the child serves the blocks at the lowest priority while the loop runs (a paced loop's
            deadlines); False for a sim-clock loop, which never sleeps and has none: lowered beside it on a
            loaded machine the child was starved until the loop's end (``writer_process._serve_lowered``).
    """

    def __init__(self, csv_path: str | Path, spill_fd: int, columns: dict, block_rows: int, row_format: str,
                 mcap: McapSpec | None = None, lowered: bool = True) -> None:
        self.csv_path = Path(csv_path)
        self.path = Path(mcap.path) if mcap is not None else None
        self.dropped_blocks = 0
        self.messages = 0
        #: rows the child wrote to ``trace.csv`` (None until it reported at close)
        self.csv_rows: int | None = None
        self.csv_error: str | None = None
        self.error: str | BaseException | None = None
        self._closed = False
        self._fault_logs = tuple(mcap.fault_logs) if mcap is not None else ()
        self._events = mcap.events if mcap is not None else None
        self._logged_faults = [0] * len(self._fault_logs)
        self._logged_events = 0
        self._markers = mcap.markers if mcap is not None else None
        self._logged_markers = 0
        self._put = 0  # blocks handed over
        rows, ncol = max(1, int(block_rows)), len(columns)
        # the ring: an unnamed shared file (memfd), mapped here and in the child; freed when both are gone
        if hasattr(os, "memfd_create"):
            ring_fd = os.memfd_create("exoframe-trace-ring")
        else:  # pragma: no cover - non-Linux
            ring_fd = os.dup(tempfile.TemporaryFile().fileno())
        size = ring_bytes(RING_BLOCKS, rows, ncol)
        os.ftruncate(ring_fd, size)
        self._mm = mmap.mmap(ring_fd, size)
        self._done = np.ndarray((1,), np.int64, self._mm, 0)
        self._ring = np.ndarray((RING_BLOCKS, rows, ncol), np.float64, self._mm, RING_OFFSET)
        # every page touched now (1-3 ms for the 3-6 MB ring): the loop's first pass through the ring otherwise
        # took a page fault per 4 kB it copied (a 1 kHz block's hand-over: 56-82 µs, pre-touched 28-31 µs)
        self._ring.fill(0.0)
        self._frame = bytearray(FRAME.size + BLOCK_PAYLOAD.size)
        FRAME.pack_into(self._frame, 0, BLOCK, BLOCK_PAYLOAD.size)
        self._stderr = tempfile.TemporaryFile()
        self._proc = subprocess.Popen([sys.executable, "-m", "exoframe.recording.writer_process", str(ring_fd),
                                       str(spill_fd)],
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._stderr,
                                      pass_fds=(ring_fd, spill_fd), close_fds=True, env=side_process_env())
        os.close(ring_fd)
        self.pid = self._proc.pid
        place_side_process(self.pid)  # off the loop's CPU (exoframe.runtime.placement)
        self._fd = self._proc.stdin.fileno()
        cfg = {"csv_path": str(self.csv_path), "row_format": row_format, "index": dict(columns),
               "block_rows": rows, "columns": ncol, "ring_blocks": RING_BLOCKS, "lowered": bool(lowered),
               "mcap": None if mcap is None else {
                   "path": str(mcap.path), "session": mcap.session, "exo_joints": mcap.exo_joints,
                   "passive_joints": tuple(mcap.passive_joints), "slave_joints": mcap.slave_joints,
                   "attachments": len(mcap.attachments), "slave_urdf": mcap.slave_urdf}}
        # the child's start-up (an interpreter, the MCAP writer's imports: ~1 s) overlaps the session's set-up
        # and the loop's first ticks: the rare start records go from a thread; until the child said it is ready
        # the loop hands it nothing and the blocks reach it from the spill file, as after a full ring
        self._handshake = threading.Thread(target=self._start_child, args=(cfg, mcap), daemon=True,
                                           name="trace-writer-start")
        self._handshake.start()

    def _start_child(self, cfg: dict, mcap) -> None:
        try:
            # rare records (blocking, in this thread); the child reads them while they are written
            self._send_blocking(START, pickle.dumps(cfg))
            for name, (media, data) in (mcap.attachments.items() if mcap is not None else ()):
                self._send_blocking(ATTACHMENT, pickle.dumps((name, media, data)))
            line = self._readline(START_TIMEOUT_S)
            if line != "ready":
                raise RuntimeError(f"the trace writer process did not start: {line or self._child_error()}")
        except BaseException as err:
            self.error = err
            self._closed = True
            self._proc.kill()
            self._proc.wait()
            if not isinstance(err, Exception):  # Ctrl-C / SIGTERM while starting: the run ends, never swallowed
                raise
            return
        os.set_blocking(self._fd, False)  # from here on the loop never waits on the channel

    def wait_ready(self, timeout_s: float | None = None) -> bool:
        """Wait for the child's start-up (at most ``timeout_s``, default ``START_TIMEOUT_S``): True when it is
        ready to take blocks, False when it failed (:attr:`error`) or is still starting. The loop never needs to:
        a block before that goes by the spill."""
        t = self._handshake
        if t is not None and timeout_s is not None:
            t.join(timeout_s)
            if t.is_alive():
                return False
        self._started(wait=True)
        return not self._closed

    def _started(self, wait: bool = False) -> bool:
        """Whether the child's start-up is over (ready, or failed: see :attr:`error`); ``wait``: wait for it."""
        t = self._handshake
        if t is None:
            return True
        if wait:
            t.join(START_TIMEOUT_S + 1.0)
        elif t.is_alive():
            return False
        self._handshake = None
        return True

    # the loop's process: after the tick's timed part ------------------------------------------------
    def write_block(self, rows: np.ndarray, first_row: int) -> None:
        """Copy a block of trace rows (the trace's rows ``first_row ..``, already in the spill file) into the
        ring and tell the writer (no waiting; on a full ring the writer reads the block from the spill later)."""
        if self._closed or not self._started():  # a starting child gets this block from the spill file
            return
        if self._put - int(self._done[0]) >= RING_BLOCKS:
            self.dropped_blocks += 1
            return
        slot = self._put % RING_BLOCKS
        k = rows.shape[0]
        self._ring[slot, :k] = rows
        BLOCK_PAYLOAD.pack_into(self._frame, FRAME.size, slot, k, first_row)
        if not self._send(self._frame):
            self.dropped_blocks += 1
            return
        self._put += 1
        self._send_new_logs()

    def close(self, n_rows: int, timeout_s: float = 120.0) -> None:
        """Send the last faults and events and the end (the trace's ``n_rows``), and wait (at most
        ``timeout_s``) for the writer process to finish ``trace.csv`` and the MCAP file (summary and footer).
        The bound is for a hung writer only: past it the writer is killed and the MCAP file has no footer, so it
        is far above the 0.1-1.4 s a finish takes (30 s truncated a 0.5 s run's recording beside a 2-process
        load and a real-time process on a 2-core machine).

        A writer that failed never fails the run's other outputs: the error stays in :attr:`error` (the MCAP's;
        the session's summary reports it) or :attr:`csv_error`, and :attr:`csv_rows` tells the trace whether
        ``trace.csv`` is complete."""
        self._started(wait=True)
        if self._closed:
            return
        self._closed = True
        os.set_blocking(self._fd, True)
        try:
            self._send_new_logs(blocking=True)
            self._send_blocking(END, END_PAYLOAD.pack(self.dropped_blocks, n_rows))
            self._proc.stdin.close()
            try:  # the run is over: the child's own priority finishes the files (writer_process._serve_lowered)
                self._proc.send_signal(signal.SIGUSR1)
            except OSError:
                pass
            line = self._readline(timeout_s)
            result = json.loads(line) if line.startswith("{") else None
            if result is None:
                raise RuntimeError(f"the trace writer process ended without a result: "
                                   f"{line or self._child_error()}")
            self.messages = int(result["messages"])
            self.csv_rows = result["csv_rows"]
            self.csv_error = result["csv_error"]
            if result["error"]:
                self.error = result["error"]
            self._proc.wait(timeout_s)
        except BaseException as err:
            self.error = self.error or err
            if self._proc.poll() is None:
                self._proc.kill()
                self._proc.wait()
        finally:
            self._stderr.close()
            self._proc.stdout.close()

    def abandon(self) -> None:
        """Close the channel without the end (the trace was never closed): the child writes what it has, as
        after a kill of this process, and exits."""
        self._started(wait=True)
        if not self._closed:
            self._closed = True
            try:
                self._proc.stdin.close()
            except OSError:
                pass

    # the channel ----------------------------------------------------------------------------------
    def _send(self, data) -> bool:
        """One non-blocking write of a whole frame (<= PIPE_BUF bytes: atomic); False if the pipe is full."""
        try:
            return os.write(self._fd, data) == len(data)
        except BlockingIOError:
            return False
        except OSError as err:  # the child is gone: stop feeding it (the trace writes its CSV from the spill)
            self._closed = True
            self.error = self.error or RuntimeError(f"the trace writer process ended during the run ({err}): "
                                                    f"{self._child_error()}")
            return False

    def _send_blocking(self, kind: bytes, payload: bytes) -> None:
        data = FRAME.pack(kind, len(payload)) + payload
        view = memoryview(data)
        while view:
            view = view[os.write(self._fd, view):]

    def _send_log(self, rec: tuple, blocking: bool) -> bool:
        payload = pickle.dumps(rec)
        if blocking:
            self._send_blocking(LOG, payload)
            return True
        data = FRAME.pack(LOG, len(payload)) + payload
        if len(data) > _PIPE_BUF:  # a long message is cut so that its frame stays one atomic write
            topic, t_s, level, name, message = rec
            return self._send_log((topic, t_s, level, name, message[: _PIPE_BUF // 2] + " ..."), blocking)
        return self._send(data)

    def _send_new_logs(self, blocking: bool = False) -> None:
        """Faults and events recorded since the last call (rare), each sent once (a full pipe: next block)."""
        for k in range(len(self._fault_logs)):
            log = self._fault_logs[k]
            while len(log) > self._logged_faults[k]:
                f = log.entries[self._logged_faults[k]]
                rec = (C.FAULTS, f.t_s, 2 if f.code == "reset" else 4, f"{f.station}:{f.source}",
                       f"{f.code}: {f.message}")
                if not self._send_log(rec, blocking):
                    return
                self._logged_faults[k] += 1
        ev = self._events
        while ev is not None and len(ev) > self._logged_events:
            e = ev[self._logged_events]
            if not self._send_log((C.EVENTS, e[0], 2, str(e[1]), " ".join(str(x) for x in e[2:])), blocking):
                return
            self._logged_events += 1
        mk = self._markers
        while mk is not None and len(mk) > self._logged_markers:
            t_s, text = mk[self._logged_markers]
            if not self._send_log((C.EPISODE, t_s, 2, "episode", text), blocking):
                return
            self._logged_markers += 1

    def _readline(self, timeout_s: float) -> str:
        """A line of the child's standard output within ``timeout_s`` ('' if none)."""
        out = self._proc.stdout
        deadline = time.monotonic() + timeout_s
        buf = b""
        while not buf.endswith(b"\n"):
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([out], [], [], left)[0]:
                break
            ch = os.read(out.fileno(), 1)
            if not ch:
                break
            buf += ch
        return buf.decode(errors="replace").strip()

    def _child_error(self) -> str:
        """The last line of the child's standard error (its traceback's message), or its exit status."""
        self._stderr.seek(0)
        lines = self._stderr.read().decode(errors="replace").strip().splitlines()
        code = self._proc.poll()
        return lines[-1] if lines else f"exit status {code}"
