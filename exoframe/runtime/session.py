"""An in-process teleoperation session: both stations on one injected clock, joined by an in-process link.

:func:`exoframe.runtime.build.build_session` makes one from a profile; :meth:`Session.run` ticks the master then
the slave station each period and records a trace; :meth:`Session.write_outputs` writes ``summary.json``,
``trace.csv`` and plots.
"""

from __future__ import annotations

import gc
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exoframe.clock import DEFAULT_SPIN_S, Clock
from exoframe.runtime.master import STAGES as MASTER_STAGES
from exoframe.runtime.master import MasterStation
from exoframe.runtime.trace import Recorder, vector_columns
from exoframe.runtime.slave import STAGES as SLAVE_STAGES
from exoframe.runtime.slave import SlaveStation
from exoframe.runtime.tick_stats import TickStats


@dataclass
class RunOptions:
    """What a run overrides on top of the profile (None: take the profile's choice)."""

    master: str | None = None
    slave: str | None = None
    mapping: str | None = None
    feedback: str | None = None
    master_config: dict | None = None
    slave_config: dict | None = None
    mapping_config: dict | None = None
    feedback_config: dict | None = None
    scene: dict | None = None
    duration_s: float = 10.0
    rate_hz: float = 500.0
    clock: str = "sim"
    #: the real clock's spin before each deadline, s (>= the period: a busy wait, never sleeps)
    spin_s: float = DEFAULT_SPIN_S
    out_dir: str | None = None
    link_delay_ticks: int = 0
    record: bool = True
    extras: dict = field(default_factory=dict)


class Session:
    """Both stations on one clock, joined by an in-process link."""

    def __init__(self, profile, opts: RunOptions, master: MasterStation, slave: SlaveStation, clock: Clock,
                 link, plugin_names: dict, faults_m, faults_s, estop) -> None:
        self.profile, self.opts, self.master, self.slave, self.clock = profile, opts, master, slave, clock
        self.link = link
        self.plugin_names = plugin_names
        self.faults_master, self.faults_slave, self.estop = faults_m, faults_s, estop
        self.n_ticks = int(round(opts.duration_s * opts.rate_hz))
        self.stats = TickStats(self.n_ticks, clock.dt_s)
        self.physics_us = np.zeros(max(1, self.n_ticks))
        self.recorder = self._make_recorder() if opts.record else None
        self.wall_s = 0.0
        self.ticks_done = 0
        self.stop_requested = False
        self.stop_reason = ""

    # trace ---------------------------------------------------------------------------------------
    def _make_recorder(self) -> Recorder:
        jn = self.master.exo.joint_names
        sn = self.slave.slave.joint_names
        cols = (["t_s"] + vector_columns("q_h_", jn) + ["ee_h_x", "ee_h_y", "ee_h_z", "ee_h_qx", "ee_h_qy",
                                                      "ee_h_qz", "ee_h_qw"]
                + ["target_x", "target_y", "target_z", "target_qx", "target_qy", "target_qz", "target_qw"]
                + vector_columns("q_r_", sn) + ["ee_r_x", "ee_r_y", "ee_r_z", "ee_r_qx", "ee_r_qy", "ee_r_qz",
                                                 "ee_r_qw"]
                + ["f_x", "f_y", "f_z", "m_x", "m_y", "m_z"] + vector_columns("tau_h_", jn)
                + ["alpha", "ik_reached", "ik_residual_m", "engaged", "fault"])
        rec = Recorder(cols, self.n_ticks)
        self._c = {
            "q_h": rec.cols(f"q_h_{jn[0]}", 7), "ee_h": rec.cols("ee_h_x", 7), "target": rec.cols("target_x", 7),
            "q_r": rec.cols(f"q_r_{sn[0]}", len(sn)), "ee_r": rec.cols("ee_r_x", 7), "wrench": rec.cols("f_x", 6),
            "tau": rec.cols(f"tau_h_{jn[0]}", 7),
        }
        self._ci = {k: rec.index[k] for k in ("t_s", "alpha", "ik_reached", "ik_residual_m", "engaged", "fault")}
        return rec

    def _record(self, t: float) -> None:
        rec, c, ci = self.recorder, self._c, self._ci
        row = rec.row
        m, s = self.master, self.slave
        row[ci["t_s"]] = t
        row[c["q_h"]] = m.state.q_rad
        row[c["ee_h"]][:3] = m.exo.ee_pos_m
        row[c["ee_h"]][3:] = m.exo.ee_quat_xyzw
        row[c["target"]][:3] = s.result.target_pos_m
        row[c["target"]][3:] = s.result.target_quat_xyzw
        row[c["q_r"]] = s.state.q_rad
        row[c["ee_r"]][:3] = s.state.ee_pos_m
        row[c["ee_r"]][3:] = s.state.ee_quat_xyzw
        row[c["wrench"]] = s.state.wrench_n
        row[c["tau"]] = m.tau_cmd
        row[ci["alpha"]] = m.fout.alpha
        row[ci["ik_reached"]] = 1.0 if s.result.reached else 0.0
        row[ci["ik_residual_m"]] = s.result.residual_m
        row[ci["engaged"]] = 1.0 if s.latched else 0.0
        row[ci["fault"]] = 1.0 if (self.faults_master.active or self.faults_slave.active) else 0.0
        rec.advance()

    # running -------------------------------------------------------------------------------------
    def start(self) -> None:
        self.clock.start()
        t = self.clock.now()
        self.master.start(t)
        self.slave.start(t)
        self.master.engage()

    def telemetry_values(self) -> dict:
        """A snapshot of the main signals (built only when an observer wants telemetry)."""
        m, s = self.master, self.slave
        return {"q_h_rad": m.state.q_rad.tolist(), "tau_h_nm": m.tau_cmd.tolist(),
                "ee_h_m": m.exo.ee_pos_m.tolist(), "target_m": s.result.target_pos_m.tolist(),
                "ee_r_m": s.state.ee_pos_m.tolist(), "wrench_n": s.state.wrench_n.tolist(),
                "alpha": m.fout.alpha, "fault": bool(self.faults_master.active or self.faults_slave.active)}

    def run(self, progress=None, before_tick=None, telemetry=None, telemetry_hz: float = 5.0) -> None:
        """Run ``n_ticks`` periods (or until :meth:`request_stop`). ``progress(i, n)`` is called ~20 times;
        ``before_tick(session, i, t)`` lets tests and the fault experiment inject events;
        ``telemetry(t, i, values)`` (the pluggy hook) is called at ``telemetry_hz``, decimated, off the
        stations' control path."""
        clock = self.clock
        decim = max(1, int(round(self.opts.rate_hz / telemetry_hz)))
        ns = time.perf_counter_ns
        stats = self.stats
        every = max(1, self.n_ticks // 20)
        wall0 = time.perf_counter()
        # everything built so far (models, plugins, buffers) moves to the permanent generation: the
        # collector's occasional passes then scan only what the loop itself allocates (shorter pauses)
        gc.collect()
        gc.freeze()
        try:
            self.start()
            t = clock.now()
            late = 0.0
            for i in range(self.n_ticks):
                if self.stop_requested:
                    break
                if before_tick is not None:
                    before_tick(self, i, t)
                phys0 = self.slave.stage_ns[3] + self.master.device.sim_ns
                c0 = ns()
                self.master.tick(t)
                self.slave.tick(t)
                c1 = ns()
                # the simulated world (slave physics, simulated operator) is not the framework's compute
                phys = self.slave.stage_ns[3] + self.master.device.sim_ns - phys0
                self.physics_us[i] = phys * 1e-3
                stats.record((c1 - c0 - phys) * 1e-3, late * 1e6)
                if self.recorder is not None:
                    self._record(t)
                if telemetry is not None and i % decim == 0:
                    telemetry(t, i, self.telemetry_values())
                self.ticks_done = i + 1
                if progress is not None and (i % every == 0 or i == self.n_ticks - 1):
                    progress(i + 1, self.n_ticks)
                late = clock.wait_next()
                t = clock.now()
        finally:
            gc.unfreeze()
            self.wall_s = time.perf_counter() - wall0
            self.master.shutdown()
            self.slave.shutdown()

    def request_stop(self, reason: str) -> None:
        """Stop after the current tick (Ctrl-C): the slave holds, files are still written."""
        self.stop_requested = True
        self.stop_reason = reason

    # results -------------------------------------------------------------------------------------
    def tracking(self) -> dict:
        """Slave end-effector vs the scaled master target over the engaged ticks, m."""
        if self.recorder is None or self.recorder.n == 0:
            return {"tracking_rms_m": None, "tracking_max_m": None}
        rows = self.recorder.rows()
        idx = self.recorder.index
        engaged = rows[:, idx["engaged"]] > 0.5
        tgt = rows[engaged][:, idx["target_x"]: idx["target_x"] + 3]
        ee = rows[engaged][:, idx["ee_r_x"]: idx["ee_r_x"] + 3]
        if len(tgt) == 0:
            return {"tracking_rms_m": None, "tracking_max_m": None}
        err = np.linalg.norm(ee - tgt, axis=1)
        return {"tracking_rms_m": float(np.sqrt(np.mean(err ** 2))), "tracking_max_m": float(err.max())}

    def stage_us_per_tick(self) -> dict:
        n = max(1, self.ticks_done)
        out = {name: float(v) * 1e-3 / n for name, v in zip(MASTER_STAGES, self.master.stage_ns)}
        out.update({name: float(v) * 1e-3 / n for name, v in zip(SLAVE_STAGES, self.slave.stage_ns)})
        return out

    def summary(self) -> dict:
        ts = self.stats.summary()
        faults = self.faults_master.to_list() + self.faults_slave.to_list()
        faults.sort(key=lambda f: (f["t_s"] is None, f["t_s"] or 0.0))
        k = max(1, self.ticks_done)
        out = {
            "profile": self.profile.name,
            "plugins": self.plugin_names,
            "ticks": self.ticks_done,
            "rate_hz": self.opts.rate_hz,
            "clock": self.opts.clock,
            "duration_s": self.ticks_done / self.opts.rate_hz,
            "wall_time_s": self.wall_s,
            "deadline_misses": ts["deadline_misses"],
            "tick_compute_us": ts["compute_us"],
            "tick_lateness_us": ts["lateness_us"],
            "world_sim_us": TickStats.percentiles(self.physics_us[:k]),
            "stage_mean_us": self.stage_us_per_tick(),
            **self.tracking(),
            "faults": faults,
            "events": [{"t_s": e[0], "kind": e[1], "upper_arm_mm": e[2], "forearm_mm": e[3]}
                       for e in self.master.events],
            "estop": {"active": self.estop.active, "source": self.estop.source},
            "stopped_early": self.stop_reason or None,
            "link": {"kind": "inprocess", "delay_ticks": self.opts.link_delay_ticks,
                     "master_end": self.link.master.stats(), "slave_end": self.link.slave.stats()},
        }
        if self.recorder is not None and self.recorder.n:
            from exoframe.experiments.contact import contact_metrics

            rows = self.recorder.rows()
            idx = self.recorder.index
            # peak / RMS contact force, and slave tracking in free space (engaged, not in contact)
            out["contact"] = contact_metrics(rows, idx)
            out["ik_unreached_ticks"] = int((rows[:, idx["ik_reached"]] < 0.5).sum())
        return out

    def write_outputs(self, out_dir: str | Path) -> dict:
        """Write ``summary.json``, ``trace.csv`` and ``tracking.png`` into ``out_dir``; returns the summary."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        summary = self.summary()
        if self.recorder is not None:
            self.recorder.write_csv(out / "trace.csv")
            from exoframe.runtime.report import plot_master, plot_tracking, write_report_md

            title = (f"{self.profile.name}: {self.plugin_names['master']} -> {self.plugin_names['slave']} "
                     f"({self.plugin_names['mapping']}, feedback {self.plugin_names['feedback']})")
            plot_tracking(self.recorder, out / "tracking.png", title=title)
            plot_master(self.recorder, out / "master.png", self.master.envelope.tau_max_nm, title=title)
            summary["files"] = {"trace": "trace.csv", "plot": "tracking.png", "master_plot": "master.png",
                                "report": "report.md"}
            write_report_md(summary, out / "report.md", ["tracking.png", "master.png"])
        (out / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False, default=_json_default))
        return summary


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
