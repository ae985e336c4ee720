"""The one per-tick trace of every run kind: one column layout, one writer, and the metrics read from it.

A run records the stations it has: an in-process session both (``master`` and ``slave`` column groups),
a networked station its own side. The columns (units in the README's ``trace.csv`` section):

* always ``t_s``;
* master group: ``q_h_<joint>`` (rad), ``ee_h_x..ee_h_qw`` (exo end-effector, m + quaternion xyzw, exo base
  frame), ``tau_h_<joint>`` (torque written, N m), ``f_ref_x..f_ref_z`` (eq. 7's F_ref, N, exo base frame),
  ``alpha`` (eq. 14 weight), ``feedback_ok``, then ``dq_h_<joint>`` (rad/s), ``passive_<joint>`` (the passive
  scapular joints, m or rad), ``arm_upper_m`` / ``arm_fore_m`` (sensed arm lengths, NaN: not sensed),
  ``fb_f_x..fb_m_z`` (the slave's wrench as the master received it, exo base frame) and ``q_d_<joint>``
  (the strategy's desired posture, eq. 10-15), then the passivity layer's master port ``pas_m_e_in_j``,
  ``pas_m_e_out_j`` (J), ``pas_m_w_j`` (the observer after the controller, J) and ``pas_m_sigma`` (the feedback
  torque's scale this tick);
* slave group: ``target_x..target_qw`` (scaled target, slave base frame), ``q_r_<joint>``,
  ``ee_r_x..ee_r_qw`` (slave end-effector), ``f_x..m_z`` (wrench on the robot, N and N m, slave base frame),
  ``ik_reached``, ``ik_residual_m``, ``engaged``, ``sample_t_s`` (the master's send time of the sample the
  target was mapped from, s of the master clock: ``target_*`` is the scaled master pose at that instant),
  then ``dq_r_<joint>`` (rad/s), ``q_c_<joint>`` / ``dq_c_<joint>`` (the joints commanded to the robot, rad
  and rad/s: the motion filter's output, held while the slave holds), and the passivity layer's slave port
  ``pas_s_e_in_j``, ``pas_s_e_out_j``, ``pas_s_w_j`` (J) and ``pas_s_beta`` (the admittance its controller added,
  m/(N s));
* always ``fault`` (1 while any recorded station is faulted), ``compute_us`` and ``late_us`` (the tick's
  compute time and start lateness, µs, as :class:`~exoframe.runtime.loop.TickStats` counts them).

One writer process per run (:class:`~exoframe.recording.writer.TraceWriterProcess`) writes ``trace.csv`` and,
unless ``--no-record``, the MCAP log (:mod:`exoframe.recording`) from the same blocks: the streamed trace and the
log are one mechanism, and the loop's process never formats text.

:class:`TraceWriter` copies each tick's values into one preallocated row (no allocation in the tick). Two modes:

* **streamed** (``path`` given: every ``exoframe run``, networked stations, sessions with ``RunOptions.out_dir``):
  the rows live in a block of :data:`BLOCK_ROWS` rows; each time it is full, :meth:`TraceWriter.record` (called
  by the loop after the tick's timed part) appends the block's exact float64 rows to an anonymous spill file
  (one unbuffered ``write``; an unlinked temp file in the same directory, so it is never seen and vanishes with
  the processes) and copies it into the writer process's shared ring (no waiting). The writer process appends
  it to ``path`` (``trace.csv``, ``%.9g``) as whole lines, at a low priority and in batches; a block the ring
  could not take is read back from the spill file, so ``trace.csv`` is whole and in order at the end (and if
  the writer process failed, :meth:`TraceWriter.close` writes it from the spill file itself). Memory is one
  block whatever the run's length; a run killed with SIGKILL leaves ``trace.csv`` with every row the spill file
  got, whole rows only (the writer process outlives the loop's to write them). The metrics
  (:func:`tracking_metrics`, :func:`contact_metrics`) and the report plots read :meth:`TraceWriter.rows`, a
  read-only memory map of the spill file: the very float64 values recorded, so the numbers are exactly those of
  an in-memory trace, with no re-parsing of the CSV.
* **in memory** (no ``path``: experiments and tests that read the rows themselves): ``(capacity, columns)``
  floats preallocated; when full it stops recording and counts the overflow rather than growing.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from exoframe.exo.dh import PASSIVE_JOINT_NAMES

#: |F_ext| above which a tick counts as in contact in the metrics, N
CONTACT_METRIC_N = 0.5
#: the first touch of a contact, s: the transient in which the surface stops the arm's approach, before any
#: feedback can act on it (a 2 kg arm on a 3e4 N/m surface rings at pi * sqrt(m / K) = 26 ms per half period);
#: the metrics report its peak apart from the sustained contact's
FIRST_TOUCH_S = 0.05
#: rows a streamed trace holds in memory and hands to the writer process at once, at most (a session's block is
#: 50 ms of ticks, up to this: 25 rows at 500 Hz, 50 at 1 kHz, a copy of ~47 kB after the tick's timed part); a
#: killed run loses at most one block. Each hand-over is two system calls (the spill file's write, the
#: channel's) plus the ring's copy: 10-row blocks took 60-85 µs each, 6-8.5 µs a tick of the 1 kHz loop (2-3 %
#: of its CPU); 50-row blocks take 100-114 µs, 2.0-2.3 µs a tick
BLOCK_ROWS = 50
#: the CSV number format (``np.savetxt``'s ``fmt``)
CSV_FMT = "%.9g"
_POSE = ("x", "y", "z", "qx", "qy", "qz", "qw")
_WRENCH = ("f_x", "f_y", "f_z", "m_x", "m_y", "m_z")
#: the passivity layer's per-tick columns (exoframe.control.passivity: its state's first four entries)
PASSIVITY_MASTER_COLUMNS = ("pas_m_e_in_j", "pas_m_e_out_j", "pas_m_w_j", "pas_m_sigma")
PASSIVITY_SLAVE_COLUMNS = ("pas_s_e_in_j", "pas_s_e_out_j", "pas_s_w_j", "pas_s_beta")


def vector_columns(prefix: str, names) -> list[str]:
    """``[prefix + n for n in names]``."""
    return [f"{prefix}{n}" for n in names]


def master_columns(joint_names) -> list[str]:
    """The master group's columns for an exoskeleton with ``joint_names``."""
    return (vector_columns("q_h_", joint_names) + vector_columns("ee_h_", _POSE)
            + vector_columns("tau_h_", joint_names) + ["f_ref_x", "f_ref_y", "f_ref_z", "alpha", "feedback_ok"]
            + vector_columns("dq_h_", joint_names) + vector_columns("passive_", PASSIVE_JOINT_NAMES)
            + ["arm_upper_m", "arm_fore_m"] + vector_columns("fb_", _WRENCH) + vector_columns("q_d_", joint_names)
            + list(PASSIVITY_MASTER_COLUMNS))


def slave_columns(joint_names) -> list[str]:
    """The slave group's columns for a robot with ``joint_names``."""
    return (vector_columns("target_", _POSE) + vector_columns("q_r_", joint_names) + vector_columns("ee_r_", _POSE)
            + ["f_x", "f_y", "f_z", "m_x", "m_y", "m_z", "ik_reached", "ik_residual_m", "engaged", "sample_t_s"]
            + vector_columns("dq_r_", joint_names) + vector_columns("q_c_", joint_names)
            + vector_columns("dq_c_", joint_names) + list(PASSIVITY_SLAVE_COLUMNS))


def _contiguous_runs(pairs) -> tuple:
    """The (column slice, source array) pairs grouped into runs of adjacent columns: ``((slice, (src, ...)),
    ...)``, each run copied into the row by one ``np.concatenate(..., out=)``."""
    runs: list = []
    for dst, src in sorted(pairs, key=lambda p: p[0].start):
        if np.asarray(src).shape != (dst.stop - dst.start,):
            raise ValueError(f"trace source for columns {dst.start}..{dst.stop} has shape {np.shape(src)}")
        if runs and runs[-1][0].stop == dst.start:
            runs[-1] = (slice(runs[-1][0].start, dst.stop), runs[-1][1] + (src,))
        else:
            runs.append((dst, (src,)))
    return tuple(runs)


def _gather_table(pairs) -> np.ndarray | None:
    """The table of :func:`~exoframe._kernels.trace_row.gather_row` for the (column slice, source) pairs: each
    source's first column, data address, length and stride; None when a source is not a 1-D float64 array with a
    positive stride (the runs' ``np.concatenate`` then copy every source)."""
    from exoframe._kernels.trace_row import TABLE_COLS

    rows = []
    for dst, src in pairs:
        if not (isinstance(src, np.ndarray) and src.dtype == np.float64 and src.ndim == 1):
            return None
        if src.shape[0] == 0:  # nothing to copy (numpy gives an empty array a stride of 0)
            continue
        if not (src.strides[0] > 0 and src.strides[0] % 8 == 0):
            return None
        rows.append((dst.start, src.ctypes.data, src.shape[0], src.strides[0] // 8))
    return np.array(rows, dtype=np.int64).reshape(-1, TABLE_COLS)


def trace_columns(master_joints=None, slave_joints=None) -> list[str]:
    """The layout of a trace recording the given sides (None: that side is not in this run)."""
    cols = ["t_s"]
    if master_joints is not None:
        cols += master_columns(master_joints)
    if slave_joints is not None:
        cols += slave_columns(slave_joints)
    return cols + ["fault", "compute_us", "late_us"]


class TraceWriter:
    """Records the stations of one run, one row per tick: streamed to ``path`` or kept in memory.

    Args:
        capacity: rows to preallocate when kept in memory (the run's tick count); unused when streamed.
        master: the :class:`~exoframe.runtime.master.MasterStation` to record, or None.
        slave: the :class:`~exoframe.runtime.slave.SlaveStation` to record, or None.
        path: the ``trace.csv`` to stream to (its directory must exist), or None to keep the rows in memory.
        block_rows: rows per block written at once when streamed.
        mcap: streamed only: the MCAP log the same writer process writes
            (:class:`~exoframe.recording.writer.McapSpec`, e.g. from
            :func:`~exoframe.recording.session_record.mcap_spec`), or None for ``trace.csv`` alone.
        lowered: streamed only: the writer process serves at the lowest priority while the loop runs (False: a
            sim-clock loop, :class:`~exoframe.recording.writer.TraceWriterProcess`).
    """

    def __init__(self, capacity: int, master=None, slave=None, path: str | Path | None = None,
                 block_rows: int = BLOCK_ROWS, mcap=None, lowered: bool = True) -> None:
        if master is None and slave is None:
            raise ValueError("a trace records at least one station")
        self.master, self.slave = master, slave
        self.columns = trace_columns(master.exo.joint_names if master is not None else None,
                                     slave.slave.joint_names if slave is not None else None)
        self.index = {c: i for i, c in enumerate(self.columns)}
        self.path = Path(path) if path is not None else None
        self._stream = self.path is not None
        rows = max(1, int(block_rows)) if self._stream else max(1, int(capacity))
        #: the preallocated rows (streamed: the current block)
        self.buffer = np.full((rows, len(self.columns)), np.nan)
        self.data = self.buffer
        self.n = 0
        self.overflow = 0
        self.row = self.buffer[0]
        self._k = 0  # streamed: rows of the current block recorded
        self._block = rows
        self._spill = None
        self._map = None
        #: the OSError that stopped the streamed trace (a full disk), or None; ``on_failure(what, err)`` is called
        #: once with it (the session raises ``recording_failed``)
        self.failed = None
        self.on_failure = None
        self._writer_reported = False
        #: streamed: the run's :class:`~exoframe.recording.writer.TraceWriterProcess` (None: in memory)
        self.writer = None
        self._open = False
        if mcap is not None and not self._stream:
            raise ValueError("only a streamed trace (one with a path) writes an MCAP log")
        if self._stream:
            from exoframe.recording.writer import TraceWriterProcess

            self._block_rows = tuple(self.buffer[i] for i in range(rows))
            self._rowfmt = ",".join([CSV_FMT] * len(self.columns)) + "\n"
            self._spill = tempfile.TemporaryFile(dir=self.path.parent, buffering=0)
            try:
                self._write_header()
                self.writer = TraceWriterProcess(self.path, self._spill.fileno(), self.index, rows, self._rowfmt,
                                                 mcap, lowered=lowered)
            except BaseException:
                self._spill.close()
                raise
            self._open = True
        pairs = self._bind()
        self._copies = _contiguous_runs(pairs)  # keeps a reference to every source: their addresses hold
        self._table = _gather_table(pairs) if pairs else None
        if self._table is not None:
            from exoframe._kernels.common import entry
            from exoframe._kernels.trace_row import gather_row

            self._gather = entry(gather_row)
        ix = self.index
        self._c_fault, self._c_compute, self._c_late = ix["fault"], ix["compute_us"], ix["late_us"]
        if master is not None:
            self._c_alpha, self._c_fb = ix["alpha"], ix["feedback_ok"]
        if slave is not None:
            self._c_reached, self._c_resid, self._c_engaged = ix["ik_reached"], ix["ik_residual_m"], ix["engaged"]
            self._c_sample_t = ix["sample_t_s"]

    def _span(self, first: str, count: int) -> slice:
        i = self.index[first]
        return slice(i, i + count)

    def _bind(self) -> tuple:
        """(column slice, source array) pairs copied every tick: the stations' own arrays, bound once."""
        pairs = []
        m, s = self.master, self.slave
        if m is not None:
            jn = m.exo.joint_names
            pairs += [(self._span(f"q_h_{jn[0]}", len(jn)), m.state.q_rad),
                      (self._span("ee_h_x", 3), m.exo.ee_pos_m), (self._span("ee_h_qx", 4), m.exo.ee_quat_xyzw),
                      (self._span(f"tau_h_{jn[0]}", len(jn)), m.tau_cmd), (self._span("f_ref_x", 3), m.fin.f_ref_n),
                      (self._span(f"dq_h_{jn[0]}", len(jn)), m.state.dq_rad_s),
                      (self._span(f"passive_{PASSIVE_JOINT_NAMES[0]}", 6), m.state.passive),
                      (self._span("arm_upper_m", 2), m.state.arm_lengths_m),
                      (self._span("fb_f_x", 6), m.report.wrench_n),
                      (self._span(f"q_d_{jn[0]}", len(jn)), m.fout.q_d_rad),
                      (self._span("pas_m_e_in_j", 4), m.passivity.state[:4])]
        if s is not None:
            sn = s.slave.joint_names
            pairs += [(self._span("target_x", 3), s.result.target_pos_m),
                      (self._span("target_qx", 4), s.result.target_quat_xyzw),
                      (self._span(f"q_r_{sn[0]}", len(sn)), s.state.q_rad),
                      (self._span("ee_r_x", 3), s.state.ee_pos_m), (self._span("ee_r_qx", 4), s.state.ee_quat_xyzw),
                      (self._span("f_x", 6), s.state.wrench_n),
                      (self._span(f"dq_r_{sn[0]}", len(sn)), s.state.dq_rad_s),
                      (self._span(f"q_c_{sn[0]}", len(sn)), s.q_cmd), (self._span(f"dq_c_{sn[0]}", len(sn)), s.dq_cmd),
                      (self._span("pas_s_e_in_j", 4), s.passivity.state[:4])]
        return tuple(pairs)

    def _write_header(self) -> None:
        with open(self.path, "wb") as f:
            f.write((",".join(self.columns) + "\n").encode())

    def record(self, t_s: float, compute_us: float = np.nan, late_us: float = np.nan) -> None:
        """Copy the stations' values of this tick (time ``t_s``, s; its compute time and start lateness, µs)
        into the next row (streamed: a full block is handed over here, once per :data:`BLOCK_ROWS` ticks)."""
        row = self.row
        row[0] = t_s
        row[self._c_compute] = compute_us
        row[self._c_late] = late_us
        if self._table is not None:  # one compiled call from the sources' addresses (21 sources: 5.4 -> 2.1 us)
            self._gather(row, self._table)
        else:  # one C call per run of adjacent columns
            for dst, srcs in self._copies:
                np.concatenate(srcs, out=row[dst])
        m, s = self.master, self.slave
        fault = False
        if m is not None:
            row[self._c_alpha] = m.fout.alpha
            row[self._c_fb] = 1.0 if m.feedback_ok else 0.0
            fault = m.faults.active
        if s is not None:
            res = s.result
            row[self._c_reached] = 1.0 if res.reached else 0.0
            row[self._c_resid] = res.residual_m
            row[self._c_engaged] = 1.0 if s.latched else 0.0
            row[self._c_sample_t] = s.sample_t_s
            fault = fault or s.faults.active
        row[self._c_fault] = 1.0 if fault else 0.0
        if self._stream:
            self.n += 1
            self._k += 1
            if self._k < self._block:
                self.row = self._block_rows[self._k]
            else:
                self.flush()
        elif self.n + 1 < self.data.shape[0]:
            self.n += 1
            self.row = self.data[self.n]
        else:
            self.overflow += 1
            self.n = self.data.shape[0]

    def flush(self) -> None:
        """Streamed: append the rows of the current block to the spill file (one write), hand them to the writer
        process (a copy into its ring, no waiting, no formatting) and start a new block."""
        k = self._k
        if not self._stream or k == 0:
            return
        blk = self.buffer[:k]
        if self.failed is not None:  # a write already failed: the trace ends there (its rows stay readable)
            self.n -= k
            self._k = 0
            self.row = self._block_rows[0]
            return
        try:  # the exact rows first: the writer process reads a block it missed from here
            wrote = self._spill.write(blk)
        except OSError as err:
            wrote, self.failed = 0, err
        if wrote != blk.nbytes:  # a full disk: keep the whole rows written, report, record no more
            row_bytes = blk.shape[1] * 8
            self.n -= k - (wrote or 0) // row_bytes
            try:
                self._spill.truncate(self.n * row_bytes)
            except OSError:
                pass
            self.failed = self.failed or OSError(28, os.strerror(28))
            self._k = 0
            self.row = self._block_rows[0]
            self._map = None
            if self.on_failure is not None:
                self.on_failure(f"{self.path.parent / '(trace spill file)'}", self.failed)
            return
        if self._open:
            self.writer.write_block(blk, self.n - k)
            if self.writer.error is not None and self.on_failure is not None and not self._writer_reported:
                self._writer_reported = True  # the writer process is gone (its own error: at close)
                self.on_failure(str(self.writer.path), self.writer.error)
        self._k = 0
        self.row = self._block_rows[0]
        self._map = None

    def close(self) -> None:
        """Streamed: hand over the last partial block and wait for the writer process to finish ``trace.csv``
        (every row, in order) and the MCAP log; the rows stay readable. Should the writer process have failed
        to write the CSV whole, it is written here from the spill file (after the run: off the tick)."""
        if not (self._stream and self._open):
            return
        self.flush()
        self._open = False
        self.writer.close(self.n)
        if self.writer.csv_rows != self.n or self.writer.csv_error is not None:
            self._rewrite_csv()

    def _rewrite_csv(self) -> None:
        """Write ``trace.csv`` whole from the spill file (the writer process did not)."""
        rows = self.rows()
        self._write_header()
        with open(self.path, "ab") as f:
            for i in range(0, rows.shape[0], 1000):
                blk = rows[i: i + 1000]
                f.write((self._rowfmt * blk.shape[0] % tuple(blk.ravel().tolist())).encode())

    def rows(self) -> np.ndarray:
        """The recorded rows (in memory: a view; streamed: a read-only map of the exact rows written)."""
        if not self._stream:
            return self.data[: min(self.n, self.data.shape[0])]
        self.flush()
        if self._map is None or self._map.shape[0] != self.n:
            if self.n == 0:
                self._map = np.empty((0, len(self.columns)))
            else:
                self._map = np.memmap(self._spill, dtype=np.float64, mode="r", shape=(self.n, len(self.columns)))
        return self._map

    def column(self, name: str) -> np.ndarray:
        """One recorded column by name (a view)."""
        return self.rows()[:, self.index[name]]

    def block(self, first: str, count: int) -> np.ndarray:
        """``count`` consecutive recorded columns from ``first`` (e.g. ``block("ee_r_x", 3)``), a view."""
        return self.rows()[:, self._span(first, count)]

    def write_csv(self, path: str | Path) -> Path:
        """Write a header line and the rows (``%.9g``), loadable by ``pandas.read_csv``.

        Streamed: finishes the streamed file (and copies it when ``path`` is another file).
        """
        path = Path(path)
        if self._stream:
            self.close()
            if path.resolve() != self.path.resolve():
                shutil.copyfile(self.path, path)
            return path
        np.savetxt(path, self.rows(), delimiter=",", header=",".join(self.columns), comments="", fmt=CSV_FMT)
        return path

    def __del__(self) -> None:
        w = getattr(self, "writer", None)
        if w is not None and getattr(self, "_open", False):
            w.abandon()  # never closed: the writer process finishes trace.csv from the spill file and exits
        f = getattr(self, "_spill", None)
        if f is not None:
            try:
                f.close()
            except Exception:
                pass


def tracking_metrics(rows: np.ndarray, index: dict) -> dict:
    """Slave end-effector against the scaled master target over the engaged ticks, m.

    ``tracking_rms_m`` / ``tracking_max_m`` (None without engaged ticks) and ``engaged_ticks``.
    """
    engaged = rows[:, index["engaged"]] > 0.5
    tgt = rows[engaged][:, index["target_x"]: index["target_x"] + 3]
    ee = rows[engaged][:, index["ee_r_x"]: index["ee_r_x"] + 3]
    if len(tgt) == 0:
        return {"tracking_rms_m": None, "tracking_max_m": None, "engaged_ticks": 0}
    err = np.linalg.norm(ee - tgt, axis=1)
    return {"tracking_rms_m": float(np.sqrt(np.mean(err ** 2))), "tracking_max_m": float(err.max()),
            "engaged_ticks": int(engaged.sum())}


def contact_metrics(rows: np.ndarray, index: dict, intended: np.ndarray | None = None,
                    wall_x_m: float | None = None, free_margin_m: float = 0.005) -> dict:
    """Contact and free-space numbers from a trace's rows (:meth:`TraceWriter.rows` / ``.index``).

    Contact: |F_ext| > ``CONTACT_METRIC_N``; ``first_touch_peak_n`` is the peak within :data:`FIRST_TOUCH_S` of
    each contact's start (the surface stopping the approach), ``sustained_peak_n`` the peak after it. Free
    space: engaged, not in contact and, when ``wall_x_m`` is
    given, the slave target at least ``free_margin_m`` in front of the wall (x, m). ``intended`` (n, 3): the
    operator's intended hand points (exo base frame), when known, for the master-side error (needs the
    master group); the slave-side error (end-effector vs the scaled master target) needs only the slave group.
    """
    k = rows.shape[0]
    f = np.nan_to_num(np.linalg.norm(rows[:, index["f_x"]: index["f_x"] + 3], axis=1))
    contact = f > CONTACT_METRIC_N
    free = (~contact) & (rows[:, index["engaged"]] > 0.5)
    if wall_x_m is not None:
        free &= rows[:, index["target_x"]] < wall_x_m - free_margin_m
    target = rows[:, index["target_x"]: index["target_x"] + 3]
    err_r = np.linalg.norm(rows[:, index["ee_r_x"]: index["ee_r_x"] + 3] - target, axis=1)
    # each contact's first FIRST_TOUCH_S (from the tick it began) vs the rest of it
    t = rows[:, index["t_s"]]
    starts = np.flatnonzero(contact & ~np.r_[False, contact[:-1]])
    first = np.zeros(k, dtype=bool)
    for i0 in starts:
        first[i0:np.searchsorted(t, t[i0] + FIRST_TOUCH_S, side="left")] = True
    first &= contact
    sustained = contact & ~first
    out = {
        "peak_force_n": float(f.max()) if k else 0.0,
        "first_touch_peak_n": float(f[first].max()) if first.any() else 0.0,
        "sustained_peak_n": float(f[sustained].max()) if sustained.any() else 0.0,
        "rms_force_n": float(np.sqrt(np.mean(f[contact] ** 2))) if contact.any() else 0.0,
        "free_rms_error_m": None,
        "free_slave_rms_m": float(np.sqrt(np.mean(err_r[free] ** 2))) if free.any() else None,
        "contact_ticks": int(contact.sum()),
        "free_ticks": int(free.sum()),
        "alpha_min": float(rows[:, index["alpha"]].min()) if k and "alpha" in index else 1.0,
    }
    if intended is not None:
        err_h = np.linalg.norm(intended[:k] - rows[:, index["ee_h_x"]: index["ee_h_x"] + 3], axis=1)
        ok = free & np.isfinite(err_h)
        out["free_rms_error_m"] = float(np.sqrt(np.mean(err_h[ok] ** 2))) if ok.any() else None
    return out
