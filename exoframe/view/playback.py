"""A recording as the view plays it: every recorded tick's state in arrays, and time -> tick.

:class:`RecordedRun` holds the rows of an exoframe MCAP recording (read with
:class:`~exoframe.recording.reader.Recording`, whose ``trace_rows`` rebuilds the trace's columns), the exo
model's arm lengths over time (the session's, then each ``/events`` ``arm_length`` change) and the faults
(``/faults``). :meth:`RecordedRun.index_at` finds the tick shown at a session time (the last one at or before
it) and :meth:`RecordedRun.fill` copies that tick into a :class:`~exoframe.view.frame.ViewFrame`, which the
live view's scene and panels draw unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from exoframe.view.frame import ViewFrame

#: ticks over which the panel's tick-compute median is taken (as the live view's)
TIMING_WINDOW_TICKS = 500


@dataclass(frozen=True)
class FaultRecord:
    """One ``/faults`` record: session time, s; ``name`` ``station:source``; a reset clears the latched faults."""

    t_s: float
    name: str
    message: str
    reset: bool


def _cols(cols: list[str], prefix: str, names) -> list[int]:
    ix = {c: i for i, c in enumerate(cols)}
    return [ix[f"{prefix}{n}"] for n in names]


class RecordedRun:
    """The recorded ticks of a run, indexed by session time.

    Args:
        t_s (n,): tick times, s, increasing.
        q_h_rad (n, 7), q_r_rad (n, m): the exo's and the slave's measured joint angles, rad.
        target_m (n, 7), ee_r_m (n, 7): the scaled target and the slave end-effector pose, position m and
            quaternion x-y-z-w, slave base frame.
        wrench_n (n, 6): the slave's external wrench, N and N m (NaN: not estimated).
        alpha (n,), engaged (n,), compute_us (n,), late_us (n,): per tick, as the trace has them.
        rate_hz: the session's tick rate (a deadline miss: compute + lateness above one period).
        arm_lengths_mm: ``(t_s, upper_arm_mm, forearm_mm)`` changes of the exo model's arm lengths, the first
            at or before ``t_s[0]``.
        faults: the ``/faults`` records in time order.
    """

    def __init__(self, t_s, q_h_rad, q_r_rad, target_m, ee_r_m, wrench_n, alpha, engaged, compute_us, late_us,
                 rate_hz: float, arm_lengths_mm, faults=()) -> None:
        self.t_s = np.asarray(t_s, dtype=float)
        n = self.t_s.shape[0]
        if n == 0:
            raise ValueError("recording has no ticks to play")
        if np.any(np.diff(self.t_s) <= 0):
            raise ValueError("recording's tick times are not increasing")
        self.q_h_rad, self.q_r_rad = np.asarray(q_h_rad, float), np.asarray(q_r_rad, float)
        self.target_m, self.ee_r_m = np.asarray(target_m, float), np.asarray(ee_r_m, float)
        self.wrench_n, self.alpha = np.asarray(wrench_n, float), np.asarray(alpha, float)
        self.engaged = np.asarray(engaged, float) > 0.5
        self.compute_us = np.asarray(compute_us, float)
        deadline_us = 1e6 / float(rate_hz)
        self.misses_cum = np.cumsum(self.compute_us + np.asarray(late_us, float) > deadline_us)
        for name, a, w in (("q_h_rad", self.q_h_rad, 7), ("target_m", self.target_m, 7), ("ee_r_m", self.ee_r_m, 7),
                           ("wrench_n", self.wrench_n, 6)):
            if a.shape != (n, w):
                raise ValueError(f"{name} has shape {a.shape}; expected ({n}, {w})")
        if self.q_r_rad.ndim != 2 or self.q_r_rad.shape[0] != n:
            raise ValueError(f"q_r_rad has shape {self.q_r_rad.shape}; expected ({n}, n_slave_joints)")
        arms = sorted(arm_lengths_mm)
        if not arms:
            raise ValueError("arm_lengths_mm needs at least the session's lengths")
        self.arm_t_s = np.array([a[0] for a in arms])
        self.arm_mm = np.array([[a[1], a[2]] for a in arms], dtype=float)
        self.faults = tuple(faults)
        self.fault_t_s = np.array([f.t_s for f in self.faults])

    @property
    def n(self) -> int:
        """Number of recorded ticks."""
        return int(self.t_s.shape[0])

    @property
    def n_slave_joints(self) -> int:
        """Number of slave joints recorded."""
        return int(self.q_r_rad.shape[1])

    @property
    def start_s(self) -> float:
        """The first tick's time, s."""
        return float(self.t_s[0])

    @property
    def end_s(self) -> float:
        """The last tick's time, s."""
        return float(self.t_s[-1])

    def index_at(self, t_s: float) -> int:
        """The tick shown at session time ``t_s``: the last one at or before it (the first before the start,
        the last after the end)."""
        if not math.isfinite(t_s):
            raise ValueError(f"playback time must be a finite number of seconds, got {t_s!r}")
        i = int(np.searchsorted(self.t_s, t_s, side="right")) - 1
        return min(max(i, 0), self.n - 1)

    def plot_window(self, i: int, window_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The plots' samples up to tick ``i``, over the last ``window_s`` s: every recorded tick (time s,
        |F_ext| N as :attr:`ViewFrame.force_n`, tracking error mm as :attr:`ViewFrame.tracking_error_m`)."""
        t_i = float(self.t_s[i])
        j = int(np.searchsorted(self.t_s, t_i - window_s, side="right"))
        f = self.wrench_n[j: i + 1, :3]
        force = np.where(np.all(np.isfinite(f), axis=1), np.sqrt(np.sum(f * f, axis=1)), 0.0)
        err = np.linalg.norm(self.ee_r_m[j: i + 1, :3] - self.target_m[j: i + 1, :3], axis=1) * 1e3
        return self.t_s[j: i + 1], force, err

    def fill(self, f: ViewFrame, i: int) -> None:
        """Copy tick ``i`` (with the arm lengths, faults and e-stop in force at its time) into ``f``."""
        t = float(self.t_s[i])
        f.t_s = t
        np.copyto(f.q_h_rad, self.q_h_rad[i])
        k = max(int(np.searchsorted(self.arm_t_s, t, side="right")) - 1, 0)
        np.copyto(f.arm_lengths_mm, self.arm_mm[k])
        np.copyto(f.q_r_rad, self.q_r_rad[i])
        np.copyto(f.target_pos_m, self.target_m[i, :3])
        np.copyto(f.target_quat_xyzw, self.target_m[i, 3:])
        np.copyto(f.ee_r_pos_m, self.ee_r_m[i, :3])
        np.copyto(f.wrench_n, self.wrench_n[i])
        f.alpha = float(self.alpha[i]) if math.isfinite(self.alpha[i]) else 0.0
        f.engaged = bool(self.engaged[i])
        f.holding = not f.engaged
        nf = int(np.searchsorted(self.fault_t_s, t, side="right")) if self.faults else 0
        latched: list[FaultRecord] = []
        for rec in self.faults[:nf]:
            if rec.reset:
                latched.clear()
            elif rec.name != "session":
                latched.append(rec)
        f.fault_lines = tuple(f"{x.name} {x.message.split(':', 1)[0]}" for x in latched[-5:])
        estops = [x for x in latched if ":estop:" in f":{x.name}"]
        f.estop_active = bool(estops)
        f.estop_source = estops[0].name.split("estop:", 1)[1] if estops else ""
        lo = max(0, i + 1 - TIMING_WINDOW_TICKS)
        window = self.compute_us[lo:i + 1]
        window = window[np.isfinite(window)]
        f.tick_compute_us = float(np.median(window)) if window.size else math.nan
        f.deadline_misses, f.ticks = int(self.misses_cum[i]), i + 1

    @classmethod
    def from_recording(cls, rec) -> "RecordedRun":
        """The ticks of a :class:`~exoframe.recording.reader.Recording` that holds both stations' sides."""
        from exoframe.recording import channels as C
        from exoframe.recording.reader import RecordingError

        sess = rec.session
        exo, slave = sess.get("exo_joints"), sess.get("slave_joints")
        if not exo or not slave:
            side = "master" if not exo else "slave"
            raise RecordingError(f"{rec.path}: the recording has no {side} side (a networked station's own log); "
                                 "exoframe view needs a run that recorded both stations")
        cols, rows = rec.trace_rows()
        ix = {c: i for i, c in enumerate(cols)}

        def block(first: str, width: int) -> np.ndarray:
            return rows[:, ix[first]: ix[first] + width]

        arms = [(-math.inf, float(sess["arm_lengths_mm"]["upper_arm"]), float(sess["arm_lengths_mm"]["forearm"]))]
        faults = []
        for topic, t_ns, _, d in rec.messages([C.EVENTS, C.FAULTS]):
            if topic == C.EVENTS and d.name == "arm_length":
                upper, fore = (float(x) for x in d.message.split()[:2])
                arms.append((t_ns * 1e-9, upper, fore))
            elif topic == C.FAULTS:
                faults.append(FaultRecord(t_ns * 1e-9, d.name, d.message, d.message.startswith("reset")))
        return cls(rows[:, 0], rows[:, _cols(cols, "q_h_", exo)], rows[:, _cols(cols, "q_r_", slave)],
                   block("target_x", 7), block("ee_r_x", 7), block("f_x", 6), rows[:, ix["alpha"]],
                   rows[:, ix["engaged"]], rows[:, ix["compute_us"]], rows[:, ix["late_us"]],
                   float(sess["rate_hz"]), arms, faults)
