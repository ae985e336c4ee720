"""The trace writer process: ``python -m exoframe.recording.writer_process RING_FD SPILL_FD``, started by
:class:`~exoframe.recording.writer.TraceWriterProcess`, one per run. It formats ``trace.csv`` and owns the
foxglove MCAP writer (when the run records one), so the loop's process only copies bytes.

Its standard input is the channel from the loop (frames, :mod:`exoframe.recording.writer`'s ``FRAME``): the
start record, the attachments, one frame per block of rows (the rows themselves are in the shared ring, the
file ``RING_FD``), fault and event records, and the end. ``SPILL_FD`` is the trace's spill file (every row, in
order): the rows of a block the loop could not hand over (a full ring) are read from it, so ``trace.csv`` and
the MCAP are whole and in order. It writes ``ready`` and, at the end, one JSON result line (messages written, the MCAP's
error, rows in ``trace.csv``, the CSV's error) to its standard output. If the channel ends without the end frame
(the loop's process was killed) it writes every whole row of the spill file (the blocks it was handed and any
it was not), flushes the MCAP and exits without its footer: the file reads as the interrupted recording it is
(``exoframe record recover`` rewrites it whole).
"""

from __future__ import annotations

import json
import mmap
import os
import pickle
import signal
import sys
import threading
import time

import numpy as np

from exoframe.exceptions import ExoframeError
from exoframe.recording import writer as W

#: rows read from the spill file at once when filling a gap of ``trace.csv``
_SPILL_CHUNK_ROWS = 1000


class _Mcap:
    """The MCAP side: rows block by block on its flush schedule; an error stops the MCAP, never the CSV."""

    def __init__(self, writer, result: dict) -> None:
        self.writer, self.result = writer, result
        self.t_flushed = 0.0
        self.block_span_s = 0.0

    def rows(self, rows: list) -> None:
        """One block's rows (a list of row lists) as the channels' messages."""
        w = self.writer
        if w is None or not rows:
            return
        try:
            if not w.started:
                w.start(rows[0][0])
                self.t_flushed = rows[0][0]
            for r in rows:
                w.write_row(r)
            k = len(rows)
            if k > 1:
                self.block_span_s = (rows[-1][0] - rows[0][0]) * k / (k - 1)
            # flush before the unflushed span could pass FLUSH_PERIOD_S with the next block
            if w.t_last - self.t_flushed + self.block_span_s >= W.FLUSH_PERIOD_S - 1e-9:
                w.flush()
                self.t_flushed = w.t_last
        except Exception as err:
            self.result["error"] = f"{type(err).__name__}: {err}"
            _close_mcap(w, 0)
            self.writer = None


class _ParentLost(ExoframeError):
    """The channel ended without the end frame."""


class _Frames:
    """The frames on the channel, read in batches: all that arrived is parsed at once."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self.buf = bytearray()
        self.pos = 0

    def next(self) -> tuple[bytes, bytes] | None:
        """The next whole frame already read ``(kind, payload)``, or None."""
        buf, pos = self.buf, self.pos
        if len(buf) - pos < W.FRAME.size:
            return None
        kind, n = W.FRAME.unpack_from(buf, pos)
        end = pos + W.FRAME.size + n
        if len(buf) < end:
            return None
        self.pos = end
        return kind, bytes(buf[pos + W.FRAME.size: end])

    def read(self) -> None:
        """Wait for more bytes on the channel (raises :class:`_ParentLost` at its end)."""
        del self.buf[: self.pos]
        self.pos = 0
        chunk = os.read(self.fd, 1 << 16)
        if not chunk:
            raise _ParentLost
        self.buf += chunk

    def wait(self) -> tuple[bytes, bytes]:
        """The next frame, waiting for it."""
        while (f := self.next()) is None:
            self.read()
        return f


class CsvAppender:
    """Appends rows to ``trace.csv`` with the trace's line format, whole lines per write, in order: a row
    missing from the blocks handed over is read from the spill file first."""

    def __init__(self, path: str, row_format: str, columns: int, spill_fd: int) -> None:
        self.f = open(path, "ab", buffering=0)  # noqa: SIM115 - open for the run, closed in close()
        self.rowfmt = row_format
        self.row_bytes = 8 * columns
        self.spill_fd = spill_fd
        self.rows = 0  # rows written so far
        self.error: str | None = None

    def write(self, flat: list, k: int) -> None:
        """``k`` rows given as one flat list of floats."""
        if self.error is None:
            try:
                self.f.write((self.rowfmt * k % tuple(flat)).encode())
            except OSError as err:  # e.g. a full disk: the loop's process rewrites the file from the spill
                self.error = f"{type(err).__name__}: {err}"
        self.rows += k

    def fill_to(self, upto: int | None, also=None, block_rows: int = 10) -> None:
        """Write the spill file's rows from the last written one up to row ``upto`` (None: every whole row);
        ``also(rows)`` (a list of row lists, ``block_rows`` at a time) gets them too (the MCAP)."""
        while upto is None or self.rows < upto:
            want = _SPILL_CHUNK_ROWS if upto is None else min(_SPILL_CHUNK_ROWS, upto - self.rows)
            data = os.pread(self.spill_fd, want * self.row_bytes, self.rows * self.row_bytes)
            k = len(data) // self.row_bytes
            if k == 0:
                return
            arr = np.frombuffer(data, np.float64, k * self.row_bytes // 8)
            self.write(arr.tolist(), k)
            if also is not None:
                arr = arr.reshape(k, -1)
                for i in range(0, k, block_rows):
                    also(arr[i: i + block_rows].tolist())

    def close(self) -> None:
        """Close the file."""
        self.f.close()


def lower_priority() -> None:
    """Yield the CPU to the loop: the lowest nice value and the batch policy (no wake-up preemption)."""
    try:
        os.nice(W.WRITER_NICE)
    except OSError:
        pass
    if hasattr(os, "sched_setscheduler") and hasattr(os, "SCHED_BATCH"):
        try:
            os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
        except OSError:
            pass


def main(argv: list[str]) -> int:
    """Run the writer on stdin (the loop's frames), the shared ring ``argv[0]`` and the spill file ``argv[1]``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C stops the loop, which then ends this process
    out = sys.stdout
    ring_fd, spill_fd = int(argv[0]), int(argv[1])
    frames = _Frames(sys.stdin.fileno())
    result = {"messages": 0, "error": None, "csv_rows": None, "csv_error": None}
    writer = csv = mcap = None
    try:
        kind, payload = frames.wait()
        if kind != W.START:
            raise RuntimeError(f"the writer process expected the start frame, got {kind!r}")
        cfg = pickle.loads(payload)
        mcfg = cfg["mcap"]
        attachments = {}
        for _ in range(mcfg["attachments"] if mcfg else 0):
            kind, payload = frames.wait()
            name, media, data = pickle.loads(payload)
            attachments[name] = (media, data)
        shape = (cfg["ring_blocks"], cfg["block_rows"], cfg["columns"])
        mm = mmap.mmap(ring_fd, W.ring_bytes(*shape))
        done = np.ndarray((1,), np.int64, mm, 0)
        ring = np.ndarray(shape, np.float64, mm, W.RING_OFFSET)
        csv = CsvAppender(cfg["csv_path"], cfg["row_format"], cfg["columns"], spill_fd)
        if mcfg is not None:
            from exoframe.recording.messages import McapMessageWriter

            writer = McapMessageWriter(mcfg["path"], cfg["index"], mcfg["session"], attachments,
                                       mcfg["exo_joints"], mcfg["passive_joints"], mcfg["slave_joints"],
                                       mcfg.get("slave_urdf"))
        mcap = _Mcap(writer, result)
        over = threading.Event()  # set by the loop's process once the run is over (SIGUSR1, kept to the end)
        signal.signal(signal.SIGUSR1, lambda *_: over.set())
        out.write("ready\n")
        out.flush()
        dropped, n_rows = _serve_lowered(frames, csv, mcap, ring, done, cfg["block_rows"], over,
                                         cfg.get("lowered", True))
        # the end, at this thread's normal priority: the loop has ended, and at the lowest one a loaded
        # machine took seconds to give the few ms of work a CPU (the run's exit waited for it)
        csv.fill_to(n_rows, mcap.rows, cfg["block_rows"])
        if mcap.writer is not None:
            mcap.writer.close(dropped)
    except _ParentLost:
        if csv is not None:  # every row the loop recorded, from the spill file
            csv.fill_to(None, mcap.rows if mcap is not None else None, cfg["block_rows"])
        if mcap is not None and mcap.writer is not None and mcap.writer.started:
            mcap.writer.flush()
        os._exit(3)  # no footer: the recording was cut off with the loop
    except BaseException as err:  # reported to the loop's process (summary.json recording.error)
        result["error"] = f"{type(err).__name__}: {err}"
        _close_mcap(writer, 0)
    if writer is not None:
        result["messages"] = writer.messages
    if csv is not None:
        csv.close()
        result["csv_rows"], result["csv_error"] = csv.rows, csv.error
    out.write(json.dumps(result) + "\n")
    out.flush()
    return 0


def _close_mcap(writer, dropped: int) -> None:
    if writer is not None and writer.started:
        try:
            writer.close(dropped)
        except BaseException:  # the first error is the one reported
            pass


def _serve_lowered(frames: _Frames, csv: CsvAppender, mcap: _Mcap, ring, done, block_rows: int,
                   over, lowered: bool = True) -> tuple[int, int]:
    """:func:`_serve` while the loop runs in a thread of its own at the lowest priority (:func:`lower_priority`:
    nice and the batch policy are per thread on Linux); this thread keeps its priority and, once the loop's
    process says the run is over (``SIGUSR1`` after its end frame, :meth:`TraceWriterProcess.close
    <exoframe.recording.writer.TraceWriterProcess.close>`), takes over the rest, since an unprivileged process
    cannot raise a lowered priority again and on a loaded machine the lowest one waited seconds for a CPU to
    read the end (``over``: the event the signal sets). The two never serve at once (``lock``, never held across
    a wait). Returns the end frame's (dropped, rows); re-raises what the serving raised.

    ``lowered`` False (a sim-clock loop: no deadline to keep, its ticks back to back on one core): the worker
    keeps the normal priority. Lowered beside a loop that never sleeps, on a loaded 2-core machine, it wrote
    no row during a 4 s run's 0.8 s loop, and the main thread then waited 0.6 s for the interpreter lock the
    starved worker held before it could even see the end (4 s runs: the end took 0.85-1.4 s)."""
    lock, box = threading.Lock(), {}

    def work() -> None:
        if lowered:
            lower_priority()
        try:
            _serve(frames, csv, mcap, ring, done, block_rows, lock, over.is_set, box)
        except BaseException as err:
            box["err"] = err

    t = threading.Thread(target=work, name="trace-writer", daemon=True)
    t.start()
    parent = os.getppid()
    while t.is_alive() and not over.is_set():
        t.join(0.02)  # (the signal's handler runs in this thread, between two waits)
        if os.getppid() != parent:  # the loop's process is gone (killed): this thread finishes the files, at
            over.set()  # its priority; the lowered worker, starved beside a load, took 2-6 s at load 5, >1 min at 10
    with lock:
        finished = "end" in box or "err" in box
    if not finished:  # the worker yields after its current frame: serve the rest here, at this thread's priority,
        # reading the channel as it comes (no batching: the loop has ended and the run's exit waits for this)
        _serve(frames, csv, mcap, ring, done, block_rows, lock, lambda: False, box, batch_s=0.0)
    if "err" in box:
        raise box["err"]
    return box["end"]


def _serve(frames: _Frames, csv: CsvAppender, mcap: _Mcap, ring, done, block_rows: int, lock, yield_now,
           box: dict, batch_s: float = W.BATCH_PERIOD_S) -> None:
    """Take the frames in batches (``batch_s`` apart; 0: each read as it comes) until the end frame
    (``box["end"]``: its (dropped, rows)) or until ``yield_now()``, asked after every frame: the lowered worker
    holds the lock for one block at most once the main thread wants to take over (on a loaded machine a whole
    batch at the lowest priority kept the main thread, and the run's exit, waiting 1.4 s). Rows the loop could
    not hand over (a full ring) are read from the spill file, in their place, for both files."""
    import select

    while True:
        with lock:
            if yield_now() or "end" in box:
                return
            while (f := frames.next()) is not None:
                kind, payload = f
                if kind == W.BLOCK:
                    slot, k, first = W.BLOCK_PAYLOAD.unpack(payload)
                    csv.fill_to(first, mcap.rows, block_rows)
                    blk = ring[slot, :k]
                    flat = blk.ravel().tolist()
                    rows = blk.tolist() if mcap.writer is not None else None
                    done[0] += 1  # the slot is copied out: the loop may reuse it
                    csv.write(flat, k)
                    if rows is not None:
                        mcap.rows(rows)
                elif kind == W.LOG:
                    if mcap.writer is not None:
                        mcap.writer.log(*pickle.loads(payload))
                elif kind == W.END:
                    box["end"] = W.END_PAYLOAD.unpack(payload)  # the caller finishes the files
                    return
                else:
                    raise RuntimeError(f"unknown frame kind {kind!r} from the loop")
                if yield_now():
                    return
        if batch_s <= 0.0:  # the one serving thread (the worker has yielded): wait for the channel itself
            with lock:
                frames.read()
            continue
        time.sleep(batch_s)  # coarse batching: let the next blocks gather before taking them
        with lock:
            if yield_now():
                return
            if select.select([frames.fd], [], [], 0)[0]:  # never a blocking read under the lock while two serve
                frames.read()


def exit_now(code: int) -> None:
    """End the process with ``code`` once :func:`main` has returned, without the interpreter's teardown.

    Why: the loop's process waits for this one to exit (``TraceWriterProcess.close`` reaps it) after reading its
    result, and tearing down numpy's, the foxglove SDK's and this package's modules took 0.03-0.13 s of a 4 s
    run's end. Nothing is left to do by then: ``trace.csv`` and the MCAP are closed (its footer written) and the
    result line is flushed. A normal exit instead while a scene model pool (``multiprocessing``) is still up:
    its own exit handlers end it."""
    mp = sys.modules.get("multiprocessing")
    if mp is not None and mp.active_children():
        sys.exit(code)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            sys.exit(code)  # a normal exit reports it
    os._exit(code)


if __name__ == "__main__":
    exit_now(main(sys.argv[1:]))
