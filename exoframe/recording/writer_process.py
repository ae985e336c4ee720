"""The MCAP writer process: ``python -m exoframe.recording.writer_process RING_FD``, started by
:class:`~exoframe.recording.writer.McapRecorder`. It owns the foxglove MCAP writer and does all the
serialisation and flushing, so the loop's process only copies bytes.

Its standard input is the channel from the loop (frames, :mod:`exoframe.recording.writer`'s ``FRAME``): the
start record, the attachments, one frame per block of rows (the rows themselves are in the shared ring, the
file ``RING_FD``), fault and event records, and the end. It writes ``ready`` and, at the end, one JSON result
line (messages written, error) to its standard output. If the channel ends without the end frame (the loop's
process was killed) it writes every block it was handed, flushes, and exits without the footer: the file reads
as the interrupted recording it is (``mcap recover`` rewrites it whole).
"""

from __future__ import annotations

import json
import mmap
import os
import pickle
import sys

import numpy as np

from exoframe.exceptions import ExoframeError
from exoframe.recording import writer as W


def _read_exact(f, n: int) -> bytes | None:
    b = f.read(n)
    return b if len(b) == n else None


def main(argv: list[str]) -> int:
    """Run the writer on stdin (the loop's frames) and the shared ring file descriptor ``argv[0]``."""
    inp = os.fdopen(sys.stdin.fileno(), "rb", buffering=1 << 16)
    out = sys.stdout
    ring_fd = int(argv[0])
    result = {"messages": 0, "error": None}
    writer = None
    try:
        head = _read_exact(inp, W.FRAME.size)
        kind, n = W.FRAME.unpack(head)
        if kind != W.START:
            raise RuntimeError(f"the writer process expected the start frame, got {kind!r}")
        cfg = pickle.loads(_read_exact(inp, n))
        attachments = {}
        for _ in range(cfg["attachments"]):
            kind, n = W.FRAME.unpack(_read_exact(inp, W.FRAME.size))
            name, media, data = pickle.loads(_read_exact(inp, n))
            attachments[name] = (media, data)
        shape = (cfg["ring_blocks"], cfg["block_rows"], cfg["columns"])
        mm = mmap.mmap(ring_fd, W.ring_bytes(*shape))
        done = np.ndarray((1,), np.int64, mm, 0)
        ring = np.ndarray(shape, np.float64, mm, W.RING_OFFSET)
        from exoframe.recording.messages import McapMessageWriter

        writer = McapMessageWriter(cfg["path"], cfg["index"], cfg["session"], attachments,
                                   cfg["exo_joints"], cfg["passive_joints"], cfg["slave_joints"])
        out.write("ready\n")
        out.flush()
        _serve(inp, writer, ring, done)
    except _ParentLost:
        if writer is not None and writer.started:
            writer.flush()
        os._exit(3)  # no footer: the recording was cut off with the loop
    except BaseException as err:  # reported to the loop's process (summary.json recording.error)
        result["error"] = f"{type(err).__name__}: {err}"
        if writer is not None and writer.started:
            try:
                writer.close()
            except BaseException:  # the first error is the one reported
                pass
    if writer is not None:
        result["messages"] = writer.messages
    out.write(json.dumps(result) + "\n")
    out.flush()
    return 0


class _ParentLost(ExoframeError):
    """The channel ended without the end frame."""


def _serve(inp, writer, ring, done) -> None:
    t_flushed = None
    block_span_s = 0.0
    while True:
        head = _read_exact(inp, W.FRAME.size)
        if head is None:
            raise _ParentLost
        kind, n = W.FRAME.unpack(head)
        payload = _read_exact(inp, n)
        if payload is None:
            raise _ParentLost
        if kind == W.BLOCK:
            slot, k = W.BLOCK_PAYLOAD.unpack(payload)
            rows = ring[slot, :k].tolist()
            done[0] += 1  # the slot is copied out: the loop may reuse it
            if not writer.started:
                writer.start(rows[0][0])
                t_flushed = rows[0][0]
            for r in rows:
                writer.write_row(r)
            if k > 1:
                block_span_s = (rows[-1][0] - rows[0][0]) * k / (k - 1)
            # flush before the unflushed span could pass FLUSH_PERIOD_S with the next block
            if writer.t_last - t_flushed + block_span_s >= W.FLUSH_PERIOD_S - 1e-9:
                writer.flush()
                t_flushed = writer.t_last
        elif kind == W.LOG:
            writer.log(*pickle.loads(payload))
        elif kind == W.END:
            (dropped,) = W.END_PAYLOAD.unpack(payload)
            writer.close(dropped)
            return
        else:
            raise RuntimeError(f"unknown frame kind {kind!r} from the loop")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
