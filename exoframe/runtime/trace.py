"""The one per-tick trace of every run kind: one column layout, one writer, and the metrics read from it.

A run records the stations it has: an in-process session both (``master`` and ``slave`` column groups),
a networked station its own side. The columns (units in the README's ``trace.csv`` section):

* always ``t_s``;
* master group: ``q_h_<joint>`` (rad), ``ee_h_x..ee_h_qw`` (exo end-effector, m + quaternion xyzw, exo base
  frame), ``tau_h_<joint>`` (torque written, N m), ``f_ref_x..f_ref_z`` (eq. 7's F_ref, N, exo base frame),
  ``alpha`` (eq. 14 weight), ``feedback_ok``;
* slave group: ``target_x..target_qw`` (scaled target, slave base frame), ``q_r_<joint>``,
  ``ee_r_x..ee_r_qw`` (slave end-effector), ``f_x..m_z`` (wrench on the robot, N and N m, slave base frame),
  ``ik_reached``, ``ik_residual_m``, ``engaged``;
* always ``fault`` (1 while any recorded station is faulted).

:class:`TraceWriter` preallocates ``(ticks, columns)`` floats and copies each tick's values into one row
(no allocation in the tick); when full it stops recording and counts the overflow rather than growing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: |F_ext| above which a tick counts as in contact in the metrics, N
CONTACT_METRIC_N = 0.5
_POSE = ("x", "y", "z", "qx", "qy", "qz", "qw")


def vector_columns(prefix: str, names) -> list[str]:
    """``[prefix + n for n in names]``."""
    return [f"{prefix}{n}" for n in names]


def master_columns(joint_names) -> list[str]:
    """The master group's columns for an exoskeleton with ``joint_names``."""
    return (vector_columns("q_h_", joint_names) + vector_columns("ee_h_", _POSE)
            + vector_columns("tau_h_", joint_names) + ["f_ref_x", "f_ref_y", "f_ref_z", "alpha", "feedback_ok"])


def slave_columns(joint_names) -> list[str]:
    """The slave group's columns for a robot with ``joint_names``."""
    return (vector_columns("target_", _POSE) + vector_columns("q_r_", joint_names) + vector_columns("ee_r_", _POSE)
            + ["f_x", "f_y", "f_z", "m_x", "m_y", "m_z", "ik_reached", "ik_residual_m", "engaged"])


def trace_columns(master_joints=None, slave_joints=None) -> list[str]:
    """The layout of a trace recording the given sides (None: that side is not in this run)."""
    cols = ["t_s"]
    if master_joints is not None:
        cols += master_columns(master_joints)
    if slave_joints is not None:
        cols += slave_columns(slave_joints)
    return cols + ["fault"]


class TraceWriter:
    """Records the stations of one run, one row per tick, into a preallocated array.

    Args:
        capacity: rows to preallocate (the run's tick count).
        master: the :class:`~exoframe.runtime.master.MasterStation` to record, or None.
        slave: the :class:`~exoframe.runtime.slave.SlaveStation` to record, or None.
    """

    def __init__(self, capacity: int, master=None, slave=None) -> None:
        if master is None and slave is None:
            raise ValueError("a trace records at least one station")
        self.master, self.slave = master, slave
        self.columns = trace_columns(master.exo.joint_names if master is not None else None,
                                     slave.slave.joint_names if slave is not None else None)
        self.index = {c: i for i, c in enumerate(self.columns)}
        self.data = np.full((max(1, int(capacity)), len(self.columns)), np.nan)
        self.n = 0
        self.overflow = 0
        self.row = self.data[0]
        self._copies = self._bind()
        ix = self.index
        self._c_fault = ix["fault"]
        if master is not None:
            self._c_alpha, self._c_fb = ix["alpha"], ix["feedback_ok"]
        if slave is not None:
            self._c_reached, self._c_resid, self._c_engaged = ix["ik_reached"], ix["ik_residual_m"], ix["engaged"]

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
                      (self._span(f"tau_h_{jn[0]}", len(jn)), m.tau_cmd), (self._span("f_ref_x", 3), m.fin.f_ref_n)]
        if s is not None:
            sn = s.slave.joint_names
            pairs += [(self._span("target_x", 3), s.result.target_pos_m),
                      (self._span("target_qx", 4), s.result.target_quat_xyzw),
                      (self._span(f"q_r_{sn[0]}", len(sn)), s.state.q_rad),
                      (self._span("ee_r_x", 3), s.state.ee_pos_m), (self._span("ee_r_qx", 4), s.state.ee_quat_xyzw),
                      (self._span("f_x", 6), s.state.wrench_n)]
        return tuple(pairs)

    def record(self, t_s: float) -> None:
        """Copy the stations' values of this tick (time ``t_s``, s) into the next row."""
        row = self.row
        row[0] = t_s
        for dst, src in self._copies:
            row[dst] = src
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
            fault = fault or s.faults.active
        row[self._c_fault] = 1.0 if fault else 0.0
        if self.n + 1 < self.data.shape[0]:
            self.n += 1
            self.row = self.data[self.n]
        else:
            self.overflow += 1
            self.n = self.data.shape[0]

    def rows(self) -> np.ndarray:
        """The recorded rows (a view)."""
        return self.data[: min(self.n, self.data.shape[0])]

    def column(self, name: str) -> np.ndarray:
        """One recorded column by name (a view)."""
        return self.rows()[:, self.index[name]]

    def block(self, first: str, count: int) -> np.ndarray:
        """``count`` consecutive recorded columns from ``first`` (e.g. ``block("ee_r_x", 3)``), a view."""
        return self.rows()[:, self._span(first, count)]

    def write_csv(self, path: str | Path) -> Path:
        """Write a header line and the rows (``%.9g``), loadable by ``pandas.read_csv``."""
        path = Path(path)
        np.savetxt(path, self.rows(), delimiter=",", header=",".join(self.columns), comments="", fmt="%.9g")
        return path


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

    Contact: |F_ext| > ``CONTACT_METRIC_N``. Free space: engaged, not in contact and, when ``wall_x_m`` is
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
    out = {
        "peak_force_n": float(f.max()) if k else 0.0,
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
