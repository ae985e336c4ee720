"""The live view's feed: the loop's latest state in a small shared-memory block, for the view's own process.

The loop's process writes (:class:`FeedWriter`, after a tick's timed part, every few ticks); the view's
process reads (:class:`FeedReader`, at its drawing rate). The block is a seqlock: a sequence counter, odd
while a write is under way, then a preallocated float64 vector of what the view draws (the exo's joints and
arm lengths, the slave's joints, the target pose, the end-effector, the wrench, alpha, engaged / holding,
the fault and e-stop flags, deadline misses and ticks, the compute time of the last
:data:`TIMING_WINDOW_TICKS` ticks) and a short UTF-8 text (the e-stop source and the latched fault lines),
rewritten only when a fault or the e-stop changes. A reader copies the block and keeps the copy only when the
counter was even and unchanged across it, so it never shows half of a write; the writer never waits. (The
stores of one process reach the other in program order on x86-64; on a weakly ordered CPU a torn copy can
slip through, and it only affects one picture: the view never writes back.)

Independent of the trace (streamed or in memory): the writer reads the stations' own records.
"""

from __future__ import annotations

import math
import time

import numpy as np

from exoframe.view.frame import ViewFrame

#: ticks over which the panel's tick-compute median is taken
TIMING_WINDOW_TICKS = 500
#: bytes of the text part (the e-stop source and up to :data:`MAX_FAULT_LINES` fault lines)
TEXT_BYTES = 1024
#: the latched fault lines the panel shows
MAX_FAULT_LINES = 5
#: how often the writer publishes at most, Hz (every tick below this rate, every few ticks above it)
PUBLISH_HZ = 250.0
#: reads that find a write under way before a reader gives up on this picture
READ_TRIES = 200
_SEP = "\x1f"  # between the text's lines: never in a fault's source or code

# the vector's fixed fields (scalars), after the variable-length joints
_SCALARS = ("t_s", "alpha", "engaged", "holding", "fault_active", "estop_active", "deadline_misses", "ticks",
            "text_version", "text_len", "pas_m_w_j", "pas_s_w_j")


class FeedLayout:
    """Where each field lies in the block's float64 vector, for a slave of ``n_slave_joints`` joints."""

    def __init__(self, n_slave_joints: int) -> None:
        n = int(n_slave_joints)
        if n < 1:
            raise ValueError(f"the view feed needs at least one slave joint, got {n_slave_joints!r}")
        self.n_slave_joints = n
        off = 0
        self.slices: dict[str, slice] = {}
        for name, width in (("q_h_rad", 7), ("arm_lengths_mm", 2), ("q_r_rad", n), ("target_pos_m", 3),
                            ("target_quat_xyzw", 4), ("ee_r_pos_m", 3), ("wrench_n", 6),
                            ("compute_us", TIMING_WINDOW_TICKS)):
            self.slices[name] = slice(off, off + width)
            off += width
        self.index = {}
        for name in _SCALARS:
            self.index[name] = off
            off += 1
        self.n_values = off
        #: bytes: the counter (int64), the vector (float64), the text
        self.nbytes = 8 + 8 * self.n_values + TEXT_BYTES


class FeedBlock:
    """The block's shared memory: an anonymous file (Linux ``memfd``, else an unlinked temporary file) mapped
    into memory, whose descriptor the view's process inherits and maps in turn. Nothing is named, so
    nothing is left behind when both processes close it.

    Args:
        nbytes: the block's size (:attr:`FeedLayout.nbytes`).
        fd: an inherited descriptor to map (the view's process); None: create a zeroed block.
    """

    def __init__(self, nbytes: int, fd: int | None = None) -> None:
        import mmap
        import os

        self.nbytes = int(nbytes)
        if fd is None:
            if hasattr(os, "memfd_create"):
                fd = os.memfd_create("exoframe-view-feed")  # close-on-exec: inherited only when passed
            else:
                import tempfile

                tmp = tempfile.TemporaryFile()
                fd = os.dup(tmp.fileno())
                tmp.close()
            os.ftruncate(fd, self.nbytes)
        self.fd = fd
        self.buffer = mmap.mmap(fd, self.nbytes)

    def close(self) -> None:
        """Unmap the block and close its descriptor (arrays made over it must be gone first)."""
        import os

        try:
            self.buffer.close()
        except BufferError:  # a view still exported: the process is ending anyway
            pass
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1


class _Block:
    """numpy views of a block: ``seq`` (1,) int64, ``values`` float64, ``text`` uint8."""

    def __init__(self, raw, layout: FeedLayout) -> None:
        self.layout = layout
        self.seq = np.frombuffer(raw, dtype=np.int64, count=1, offset=0)
        self.values = np.frombuffer(raw, dtype=np.float64, count=layout.n_values, offset=8)
        self.text = np.frombuffer(raw, dtype=np.uint8, count=TEXT_BYTES, offset=8 + 8 * layout.n_values)


def publish_every(rate_hz: float) -> int:
    """Ticks between two publications at tick rate ``rate_hz``: at most :data:`PUBLISH_HZ` a second."""
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"tick rate must be a positive number of Hz, got {rate_hz!r}")
    return max(1, int(math.ceil(rate_hz / PUBLISH_HZ)))


class FeedWriter:
    """Publishes an in-process session's latest state into a block (the loop's process, off the timed part).

    Call :meth:`after_tick` after every tick (``TickLoop``'s ``after_tick``): it publishes every
    :func:`publish_every` ticks, copying into preallocated views (no arrays, lists or dicts built); only a new
    fault or e-stop rewrites the text, which builds its string once.

    Args:
        session: the :class:`~exoframe.runtime.session.Session`.
        raw: the block's buffer (:attr:`FeedBlock.buffer`).
        layout: its :class:`FeedLayout` (for ``session.slave.n`` joints).
    """

    def __init__(self, session, raw, layout: FeedLayout) -> None:
        if layout.n_slave_joints != session.slave.n:
            raise ValueError(f"feed layout is for {layout.n_slave_joints} slave joints; the slave has "
                             f"{session.slave.n}")
        self.session = session
        self.master, self.slave, self.stats = session.master, session.slave, session.loop.stats
        self.faults = (session.faults_master, session.faults_slave)
        self.estop = session.estop
        b = _Block(raw, layout)
        self._seq_arr, self._v, self._text = b.seq, b.values, b.text
        sl, ix = layout.slices, layout.index
        v = self._v
        self._q_h, self._arms, self._q_r = v[sl["q_h_rad"]], v[sl["arm_lengths_mm"]], v[sl["q_r_rad"]]
        self._tp, self._tq = v[sl["target_pos_m"]], v[sl["target_quat_xyzw"]]
        self._ee, self._w = v[sl["ee_r_pos_m"]], v[sl["wrench_n"]]
        self._ring = v[sl["compute_us"]]
        # the scalars and the counter through memoryviews: a store costs a fraction of a numpy item store
        mv = memoryview(raw)
        self._seq_mv = mv[:8].cast("q")
        self._s = mv[8:8 + 8 * layout.n_values].cast("d")
        self._i_arm, self._i_ring = sl["arm_lengths_mm"].start, sl["compute_us"].start
        self._ring[:] = math.nan
        (self._i_t, self._i_alpha, self._i_eng, self._i_hold, self._i_fault, self._i_estop, self._i_miss,
         self._i_ticks, self._i_tver, self._i_tlen, self._i_pas_m, self._i_pas_s) = (ix[n] for n in _SCALARS)
        self._pas_m, self._pas_s = session.master.passivity.state, session.slave.passivity.state
        self.every = publish_every(session.opts.rate_hz)
        self.seq = 0
        self.published = 0
        self._ring_done = 0  # ticks whose compute time is in the ring
        self._text_key = (-1, -1, False, False, False)
        self._text_version = 0

    def after_tick(self, i: int, t: float) -> None:  # noqa: ARG002 - the loop's after_tick(i, t)
        """Publish after tick ``i`` when it is a publishing tick."""
        if i % self.every == 0:
            self.publish()

    def publish(self) -> None:
        """Write the stations' current records into the block (a seqlock write: counter odd, data, even)."""
        m, s, st = self.master, self.slave, self.stats
        fm, fs = self.faults
        es = self.estop
        if (len(fm) != self._text_key[0] or len(fs) != self._text_key[1] or fm.active != self._text_key[2]
                or fs.active != self._text_key[3] or es.active != self._text_key[4]):
            self._new_text()  # a fault or the e-stop changed: rare, the one place a string is built
        self.seq += 1
        sv = self._s
        self._seq_mv[0] = self.seq  # odd: a write is under way
        sv[self._i_t] = m.t
        self._q_h[:] = m.state.q_rad
        sv[self._i_arm] = m.exo.upper_arm_mm
        sv[self._i_arm + 1] = m.exo.forearm_mm
        self._q_r[:] = s.state.q_rad
        self._tp[:] = s.result.target_pos_m
        self._tq[:] = s.result.target_quat_xyzw
        self._ee[:] = s.state.ee_pos_m
        self._w[:] = s.state.wrench_n
        sv[self._i_alpha] = m.fout.alpha
        sv[self._i_pas_m] = self._pas_m[2]  # the passivity layer's observers after their controllers, J
        sv[self._i_pas_s] = self._pas_s[2]
        sv[self._i_eng] = 1.0 if m.engaged else 0.0
        sv[self._i_hold] = 1.0 if s.holding else 0.0
        sv[self._i_fault] = 1.0 if (fm.active or fs.active) else 0.0
        sv[self._i_estop] = 1.0 if es.active else 0.0
        n = st.n
        sv[self._i_miss] = st.misses
        sv[self._i_ticks] = n
        # the compute times of the ticks since the last publication, into the ring (tick j at j % window)
        cap, r0, comp = st.capacity, self._i_ring, st.compute_us
        j = max(self._ring_done, n - min(cap, TIMING_WINDOW_TICKS))
        while j < n:
            sv[r0 + j % TIMING_WINDOW_TICKS] = comp[j % cap]
            j += 1
        self._ring_done = n
        if self._pending_text is not None:
            data = self._pending_text
            self._text[:len(data)] = np.frombuffer(data, dtype=np.uint8)
            sv[self._i_tlen] = len(data)
            sv[self._i_tver] = self._text_version
            self._pending_text = None
        self.seq += 1
        self._seq_mv[0] = self.seq  # even: the block is whole
        self.published += 1

    _pending_text: bytes | None = None

    def _new_text(self) -> None:
        fm, fs = self.faults
        es = self.estop
        self._text_key = (len(fm), len(fs), fm.active, fs.active, es.active)
        lines = [f"{x.station} {x.source} {x.code}" for log in (fm, fs) if log.active for x in log.entries]
        parts = [es.source if es.active else "", *lines[-MAX_FAULT_LINES:]]
        data = _SEP.join(" ".join(p.split()) for p in parts).encode("utf-8")[:TEXT_BYTES]
        self._pending_text = data.decode("utf-8", "ignore").encode("utf-8")  # never half a character
        self._text_version += 1


class FeedReader:
    """Copies the block into a :class:`ViewFrame` (the view's process, at its drawing rate).

    Args:
        raw: the buffer of the block the loop's process writes (:attr:`FeedBlock.buffer`).
        layout: its :class:`FeedLayout`.
    """

    def __init__(self, raw, layout: FeedLayout) -> None:
        b = _Block(raw, layout)
        self.layout = layout
        self._seq, self._v, self._text = b.seq, b.values, b.text
        self._copy = np.zeros(layout.n_values)
        self._text_copy = np.zeros(TEXT_BYTES, dtype=np.uint8)
        self._text_version = 0.0
        self._estop_source = ""
        self._fault_lines: tuple[str, ...] = ()
        self.seq = 0
        self.torn = 0

    @property
    def published(self) -> int:
        """The block's sequence counter now (0: nothing published yet; odd: a write under way)."""
        return int(self._seq[0])

    @property
    def values(self) -> np.ndarray:
        """The vector of the last whole write :meth:`read_raw` kept (the reader's own copy)."""
        return self._copy

    @property
    def text_bytes(self) -> np.ndarray:
        """The text part of the last whole write :meth:`read_raw` kept (the reader's own copy)."""
        return self._text_copy

    def read_raw(self) -> bool:
        """Copy the latest whole write into :attr:`values` / :attr:`text_bytes`; False (copies untouched) when
        nothing was published yet or every try found a write under way."""
        for _ in range(READ_TRIES):
            s1 = int(self._seq[0])
            if s1 == 0:
                return False
            if s1 & 1:
                self.torn += 1
                time.sleep(0)
                continue
            np.copyto(self._copy, self._v)
            np.copyto(self._text_copy, self._text)
            if int(self._seq[0]) == s1:
                self.seq = s1
                return True
            self.torn += 1
        return False

    def read(self, f: ViewFrame) -> bool:
        """Fill ``f`` from the latest whole write; False (``f`` untouched) when nothing was published yet or
        every try found a write under way."""
        if not self.read_raw():
            return False
        self._fill(f)
        return True

    def _fill(self, f: ViewFrame) -> None:
        c, sl, ix = self._copy, self.layout.slices, self.layout.index
        f.t_s = float(c[ix["t_s"]])
        for name in ("q_h_rad", "arm_lengths_mm", "q_r_rad", "target_pos_m", "target_quat_xyzw", "ee_r_pos_m",
                     "wrench_n"):
            np.copyto(getattr(f, name), c[sl[name]])
        f.alpha = float(c[ix["alpha"]])
        f.passivity_w_j[:] = (c[ix["pas_m_w_j"]], c[ix["pas_s_w_j"]])
        f.engaged, f.holding = bool(c[ix["engaged"]]), bool(c[ix["holding"]])
        f.estop_active = bool(c[ix["estop_active"]])
        f.deadline_misses, f.ticks = int(c[ix["deadline_misses"]]), int(c[ix["ticks"]])
        ring = c[sl["compute_us"]]
        ring = ring[np.isfinite(ring)]
        f.tick_compute_us = float(np.median(ring)) if ring.size else math.nan
        version = c[ix["text_version"]]
        if version != self._text_version:
            n = int(c[ix["text_len"]])
            parts = bytes(self._text_copy[:n]).decode("utf-8", "replace").split(_SEP)
            self._estop_source, self._fault_lines = parts[0], tuple(p for p in parts[1:] if p)
            self._text_version = version
        f.estop_source = self._estop_source if f.estop_active else ""
        f.fault_lines = self._fault_lines if bool(c[ix["fault_active"]]) else ()
