"""An in-process teleoperation session: both stations on one injected clock, joined by an in-process link.

:func:`exoframe.runtime.build.build_session` makes one from a profile; :meth:`Session.run` ticks the master then
the slave station each period and records a trace; :meth:`Session.write_outputs` writes ``summary.json``,
``trace.csv`` and plots.

With ``RunOptions.out_dir`` the trace streams to ``out_dir/trace.csv`` during the run
(:mod:`exoframe.runtime.trace`); the directory was checked and cleared of a previous run's files before any
plugin was built (:func:`exoframe.runtime.outputs.prepare_out_dir`, called by ``build_session``), and the
summary and report are written atomically at the end, ``summary.json`` last: a directory with a
``summary.json`` holds one complete run, one without it a killed run's trace prefix.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exoframe.clock import DEFAULT_SPIN_S, Clock
from exoframe.exceptions import StartupError
from exoframe.runtime.end_to_end import end_to_end_metrics
from exoframe.runtime.loop import TickLoop, world_ns_of
from exoframe.runtime.master import STAGES as MASTER_STAGES
from exoframe.runtime.master import MasterStation
from exoframe.runtime.outputs import write_json_atomic
from exoframe.runtime.realtime import DEFAULT_PRIORITY, RealtimeScheduling
from exoframe.runtime.slave import STAGES as SLAVE_STAGES
from exoframe.runtime.slave import SlaveStation
from exoframe.runtime.trace import BLOCK_ROWS, TraceWriter, contact_metrics, tracking_metrics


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
    #: how the sim clock measures a tick's compute: None / ``"cpu"`` (the loop thread's CPU time) or ``"wall"``
    #: (:class:`~exoframe.clock.SimClock`); the real clock's is wall time
    compute_basis: str | None = None
    out_dir: str | None = None
    link_delay_ticks: int = 0
    record: bool = True
    #: with ``out_dir`` and ``record``: also stream the MCAP log ``out_dir/run.mcap`` (``--no-record``: off)
    mcap: bool = True
    #: a paced run's loop thread: ``"auto"`` (SCHED_FIFO where allowed), ``"require"`` or ``"off"``
    #: (:mod:`exoframe.runtime.realtime`)
    realtime: str = "auto"
    #: its SCHED_FIFO priority, 1-99
    realtime_priority: int = DEFAULT_PRIORITY
    #: the loop thread's CPU (None: not placed) and the side processes' CPUs (None: all the others), memory
    #: locked on a paced clock, the collector frozen during the loop (:mod:`exoframe.runtime.placement`)
    loop_cpu: int | None = None
    side_cpus: tuple[int, ...] | None = None
    mlock: bool = True
    gc_freeze: bool = True
    extras: dict = field(default_factory=dict)


#: the longest a real-clock loop waits for the recording writer's start-up before its first tick, s
READY_WAIT_S = 5.0


class Session:
    """Both stations on one clock, joined by an in-process link, run by the one :class:`TickLoop`."""

    def __init__(self, profile, opts: RunOptions, master: MasterStation, slave: SlaveStation, clock: Clock,
                 link, plugin_names: dict, faults_m, faults_s, estop, realtime: RealtimeScheduling,
                 placement=None) -> None:
        self.profile, self.opts, self.master, self.slave, self.clock = profile, opts, master, slave, clock
        self.link = link
        self.plugin_names = plugin_names
        self.faults_master, self.faults_slave, self.estop = faults_m, faults_s, estop
        self.n_ticks = int(round(opts.duration_s * opts.rate_hz))
        path = Path(opts.out_dir) / "trace.csv" if opts.out_dir is not None else None
        # a block spans at most 50 ms, so the writer process can flush the MCAP every 100 ms of session time at any rate
        block = max(1, min(BLOCK_ROWS, int(opts.rate_hz * 0.05)))
        spec = None
        if opts.record and path is not None and opts.mcap:
            from exoframe.recording.session_record import mcap_spec

            spec = mcap_spec(opts.out_dir, profile, opts, master, slave, (faults_m, faults_s))
        # streamed: one writer process writes trace.csv and (spec) run.mcap from the trace's blocks; lowered
        # beside a paced loop only (a sim-clock loop has no deadline, and starved its lowered writer)
        self.trace = (TraceWriter(self.n_ticks, master, slave, path=path, block_rows=block, mcap=spec,
                                  lowered=clock.paced) if opts.record else None)
        #: the writer process of the MCAP log (exoframe.recording), None without one
        self.recorder = self.trace.writer if spec is not None else None
        from exoframe.recording.failures import RecordingFailures

        #: output writes that failed (exoframe.recording.failures): each a recording_failed fault
        self.recording_failures = RecordingFailures()
        if self.trace is not None:
            self.trace.on_failure = self._recording_failed
        stations = (_NamedStart(master, f"master device {plugin_names.get('master')!r} (feedback "
                                        f"{plugin_names.get('feedback')!r})"),
                    _NamedStart(slave, f"slave robot {plugin_names.get('slave')!r}"))
        self.loop = TickLoop(stations, clock, self.n_ticks, world_ns=world_ns_of(master, slave),
                             engage=master, trace=self.trace, source=master.device,
                             realtime=realtime, placement=placement)

    @property
    def ticks_done(self) -> int:
        """Ticks run so far."""
        return self.loop.ticks_done

    @property
    def wall_s(self) -> float:
        """Wall time of the last :meth:`run`, s."""
        return self.loop.wall_s

    @property
    def stop_reason(self) -> str:
        """Why the run stopped early ("" when it ran its length)."""
        return self.loop.stop_reason

    # running -------------------------------------------------------------------------------------
    def start(self) -> None:
        """Start the clock and both stations, and engage (for callers that tick the stations themselves)."""
        self.loop.start()

    def telemetry_values(self) -> dict:
        """A snapshot of the main signals (built only when an observer wants telemetry)."""
        m, s = self.master, self.slave
        return {"q_h_rad": m.state.q_rad.tolist(), "tau_h_nm": m.tau_cmd.tolist(),
                "ee_h_m": m.exo.ee_pos_m.tolist(), "target_m": s.result.target_pos_m.tolist(),
                "ee_r_m": s.state.ee_pos_m.tolist(), "wrench_n": s.state.wrench_n.tolist(),
                "alpha": m.fout.alpha, "fault": bool(self.faults_master.active or self.faults_slave.active)}

    def run(self, progress=None, before_tick=None, telemetry=None, telemetry_hz: float = 5.0,
            after_tick=None) -> None:
        """Run ``n_ticks`` periods (or until :meth:`request_stop`). ``progress(i, n)`` is called ~20 times;
        ``before_tick(session, i, t)`` lets tests and the fault experiment inject events;
        ``telemetry(t, i, values)`` (the pluggy hook) is called at ``telemetry_hz``, decimated, off the
        stations' control path; ``after_tick(i, t)`` after each tick's timed part (the live view's feed)."""
        bt = (lambda i, t: before_tick(self, i, t)) if before_tick is not None else None
        tm = (lambda t, i: telemetry(t, i, self.telemetry_values())) if telemetry is not None else None
        writer = self.trace.writer if self.trace is not None else None
        if writer is not None and self.opts.clock == "real":
            # a paced loop starts once the recording writer's start-up (its imports, the robots' models: ~0.3 s
            # of CPU) is over, so that burst never shares the machine with the first second of ticks (on a
            # 2-core VM it raised the loop thread's CPU per tick over a 3 s run by ~10 %); a sim-clock run has
            # no deadline to protect and does not wait (its blocks wait in the spill file); a writer slower than
            # READY_WAIT_S to start is not waited for further (its blocks go by the spill, as before)
            writer.wait_ready(timeout_s=READY_WAIT_S)
        try:
            self.loop.run(before_tick=bt, after_tick=after_tick, progress=progress, telemetry=tm,
                          telemetry_every=max(1, int(round(self.opts.rate_hz / telemetry_hz))))
        finally:
            if self.trace is not None:
                self.trace.flush()

    def request_stop(self, reason: str) -> None:
        """Stop after the current tick (Ctrl-C): the slave holds, files are still written."""
        self.loop.request_stop(reason)

    # results -------------------------------------------------------------------------------------
    def tracking(self) -> dict:
        """Slave end-effector vs the scaled master target over the engaged ticks, m."""
        if self.trace is None or self.trace.n == 0:
            return {"tracking_rms_m": None, "tracking_max_m": None}
        m = tracking_metrics(self.trace.rows(), self.trace.index)
        return {"tracking_rms_m": m["tracking_rms_m"], "tracking_max_m": m["tracking_max_m"]}

    def end_to_end(self) -> dict:
        """The slave end-effector against the scaled master pose at the same instant, and the lag between them
        (:func:`~exoframe.runtime.end_to_end.end_to_end_metrics`; one clock). The pose is the one the master
        sent, after its command filter; ``command_filter_lag_ms`` is that filter's stated lag, which comes on
        top (:mod:`exoframe.control.command_filter`)."""
        rows = self.trace.rows() if self.trace is not None else np.empty((0, 0))
        out = end_to_end_metrics(rows, self.trace.index if self.trace is not None else {}, 1.0 / self.opts.rate_hz)
        out["command_filter_lag_ms"] = self.master.command_filter.lag_s * 1e3
        return out

    def stage_us_per_tick(self) -> dict:
        """Mean time per tick of each station stage, us."""
        n = max(1, self.ticks_done)
        out = {name: float(v) * 1e-3 / n for name, v in zip(MASTER_STAGES, self.master.stage_ns)}
        out.update({name: float(v) * 1e-3 / n for name, v in zip(SLAVE_STAGES, self.slave.stage_ns)})
        return out

    def summary(self) -> dict:
        """The run's summary (plugins, timing, tracking, faults, link, contact) as a JSON-ready dict."""
        timing = self.loop.timing_summary()
        faults = self.faults_master.to_list() + self.faults_slave.to_list()
        faults.sort(key=lambda f: (f["t_s"] is None, f["t_s"] or 0.0))
        out = {
            "profile": self.profile.name,
            "plugins": self.plugin_names,
            "ticks": self.ticks_done,
            "rate_hz": self.opts.rate_hz,
            "clock": self.opts.clock,
            "duration_s": self.ticks_done / self.opts.rate_hz,
            "wall_time_s": self.wall_s,
            **timing,
            "stage_mean_us": self.stage_us_per_tick(),
            **self.tracking(),
            "end_to_end": self.end_to_end(),
            "haptic_round_trip_ms": self.master.haptic_round_trip_ms(),
            "faults": faults,
            "events": [_event_dict(e) for e in self.master.events],
            "estop": {"active": self.estop.active, "source": self.estop.source},
            "stopped_early": self.stop_reason or None,
            "latch_clearance_m": self.slave.latch_clearance_m,  # the scene's clearance at the latch (start_in_contact)
            "contact_rate_removal": self.slave.contact_rate.summary(),  # what the slave's shaping did in contact
            **({"episodes": self.opts.extras["episode_loop"].summary()} if "episode_loop" in self.opts.extras
               else {}),
            "link": {"kind": "inprocess", "delay_ticks": self.opts.link_delay_ticks,
                     "master_end": self.link.master.stats(), "slave_end": self.link.slave.stats()},
        }
        diag = getattr(self.master.device, "diagnostics", None)
        if callable(diag):  # e.g. the AIMech CAN buses' error frames, bus-off reports, transmit errors
            out["device"] = diag()
        if self.trace is not None and self.trace.n:
            rows = self.trace.rows()
            idx = self.trace.index
            # peak / RMS contact force, and slave tracking in free space (engaged, not in contact)
            out["contact"] = contact_metrics(rows, idx)
            from exoframe.runtime.operator_feel import operator_feel

            out["operator_feel"] = operator_feel(rows, idx)  # F_ref (eq. 7) reflected to the operator in contact
            out["ik_unreached_ticks"] = int((rows[:, idx["ik_reached"]] < 0.5).sum())
        return out

    def _recording_failed(self, what: str, err: BaseException) -> None:
        """A write during the run failed: recording_failed on both stations (their safe state), unless the
        profile's ``[safety.recording] on_failure`` is ``"run_on"`` (then only reported)."""
        from exoframe.safety import faults as F

        rec = self.recording_failures.add(what, err)
        if self.profile.safety.recording.on_failure == "safe_state":
            t = self.clock.now()
            for log in (self.faults_master, self.faults_slave):
                log.raise_fault(t, "recording", F.RECORDING_FAILED, rec["message"])

    def write_outputs(self, out_dir: str | Path, plots=None) -> dict:
        """Write ``trace.csv``, the plots, ``report.md`` and ``summary.json`` (last) into ``out_dir``; returns
        the summary. The report and the summary are written atomically; JSON has null for non-finite numbers.

        ``plots``: a started :class:`~exoframe.runtime.plot_process.PlotProcess` that draws the two plots
        while the trace writer finishes (a plot it did not draw is drawn here, its error recorded as without it).
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        fails = self.recording_failures  # every write is tried; each failure is named (recording_failed)
        if self.trace is not None and plots is not None:
            title = self._plot_title()
            plots = plots if plots.submit(self.trace, out / "tracking.png", out / "master.png",
                                          self.master.envelope.tau_max_nm, title) else None
        summary = self.summary()
        if self.trace is not None:
            with fails.guard(out / "trace.csv"):
                self.trace.write_csv(out / "trace.csv")
            from exoframe.runtime.report import write_report_md

            drawn = plots.result() if plots is not None else {}
            for name in ("tracking.png", "master.png"):
                if str(out / name) not in drawn or drawn[str(out / name)] is not None:
                    with fails.guard(out / name):
                        self._plot(name, out / name)
            summary["files"] = {"trace": "trace.csv", "plot": "tracking.png", "master_plot": "master.png",
                                "report": "report.md"}
            if self.recorder is not None:
                summary["files"]["recording"] = self.recorder.path.name
                err = self.recorder.error
                summary["recording"] = {"messages": self.recorder.messages,
                                        "dropped_blocks": self.recorder.dropped_blocks,
                                        "error": f"{type(err).__name__}: {err}" if err is not None else None}
                if err is not None and "Errno" in str(err) and not any(
                        r["file"] == str(self.recorder.path) for r in fails.records):
                    import errno as _errno
                    import re

                    m = re.search(r"Errno (\d+)", str(err))
                    no = int(m.group(1)) if m else None
                    fails.add(self.recorder.path, OSError(no, _errno.errorcode.get(no, str(err))))
        self._report_recording_failures(summary)
        if self.trace is not None:
            with fails.guard(out / "report.md"):
                write_report_md(summary, out / "report.md", ["tracking.png", "master.png"])
        with fails.guard(out / "summary.json"):
            self._report_recording_failures(summary)
            write_json_atomic(out / "summary.json", summary)
        self._report_recording_failures(summary)
        return summary

    def _plot_title(self) -> str:
        n = self.plugin_names
        return f"{self.profile.name}: {n['master']} -> {n['slave']} ({n['mapping']}, feedback {n['feedback']})"

    def _plot(self, name: str, path: Path) -> None:
        """Draw the report's plot ``name`` (tracking.png or master.png) in this process."""
        from exoframe.runtime.report import plot_master, plot_tracking

        if name == "tracking.png":
            plot_tracking(self.trace, path, title=self._plot_title())
        else:
            plot_master(self.trace, path, self.master.envelope.tau_max_nm, title=self._plot_title())

    def _report_recording_failures(self, summary: dict) -> None:
        """Put the failed writes into ``summary`` (``recording_failed``, and a fault record each)."""
        from exoframe.safety import faults as F

        recs = self.recording_failures.records
        summary["recording_failed"] = [{k: r[k] for k in ("file", "errno", "errno_name", "error")} for r in recs]
        listed = {f["message"] for f in summary["faults"] if f["code"] == F.RECORDING_FAILED}
        t_end = self.ticks_done / self.opts.rate_hz  # written after the run: at its end, session time
        for r in recs:
            if r["message"] not in listed:
                summary["faults"].append({"t_s": t_end, "station": "session", "source": "recording",
                                          "code": F.RECORDING_FAILED, "message": r["message"]})


def _event_dict(e: tuple) -> dict:
    """A master event for summary.json: an arm-length update names its lengths, any other its text."""
    if e[1] == "arm_length":
        return {"t_s": e[0], "kind": e[1], "upper_arm_mm": e[2], "forearm_mm": e[3]}
    return {"t_s": e[0], "kind": e[1], "text": " ".join(str(x) for x in e[2:])}


class _NamedStart:
    """A station as the loop sees it, whose ``start`` failure names the plugins (``tick`` and ``shutdown`` are
    the station's own bound methods: nothing is added to the tick)."""

    def __init__(self, station, what: str) -> None:
        self.station, self.what = station, what
        self.tick = station.tick
        self.shutdown = station.shutdown

    def start(self, t_s: float) -> None:
        try:
            self.station.start(t_s)
        except Exception as err:
            raise StartupError(f"{self.what} failed to start: {type(err).__name__}: {err}") from err

