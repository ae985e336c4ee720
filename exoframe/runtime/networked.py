"""One station of a networked run: ``exoframe run --role master|slave --link zenoh``.

Each process builds only its own station (a station never imports the other side's plugins), opens its end
of the Zenoh link, waits for the peer, then ticks on the real clock. Each side writes its own ``summary.json``
(with the link health), ``trace.csv`` and MCAP log ``run.mcap`` (its own side's channels, docs/recording.md):
the output directory is checked and cleared of a previous run's
files before the station is built, the trace streams to it during the run (a killed station leaves its
prefix), and the summary is written atomically at the end with null for non-finite numbers.
"""

from __future__ import annotations

import signal
import sys
from pathlib import Path

from exoframe.clock import make_clock
from exoframe.runtime.end_to_end import end_to_end_metrics
from exoframe.runtime.loop import TickLoop, world_ns_of
from exoframe.runtime.outputs import prepare_out_dir, write_json_atomic
from exoframe.runtime.realtime import RealtimeScheduling
from exoframe.runtime.trace import BLOCK_ROWS, TraceWriter, tracking_metrics


def run_networked(profile, opts, role: str, link_config, out_dir, peer_timeout_s: float = 10.0,
                  after_loop=None) -> int:
    """Run one station (``role``: ``"master"`` or ``"slave"``) over the Zenoh link until ``opts.duration_s``
    or a signal; write its ``summary.json`` and ``trace.csv`` into ``out_dir``; 0, or 130 when stopped early.
    ``after_loop()`` (optional) is called once the loop has ended and this function's signal handlers are gone.

    ``opts`` is the run's :class:`~exoframe.runtime.session.RunOptions` (a networked station always runs on
    the real clock); ``link_config`` the :class:`~exoframe.link.zenoh_config.ZenohLinkConfig`.
    """
    from exoframe.link.zenoh_link import open_zenoh_end
    from exoframe.runtime.build import build_master_station, build_slave_station, make_estop, plugin_names
    from exoframe.runtime.placement import CpuPlacement
    from exoframe.safety.faults import FaultLog

    if role not in ("master", "slave"):
        raise ValueError(f"a networked station's role is 'master' or 'slave', got {role!r}")
    cfg = link_config
    realtime = RealtimeScheduling(opts.realtime, opts.realtime_priority)  # a bad mode is refused first
    placement = CpuPlacement.from_options(opts)
    placement.enter_side()  # a refused require: before the link opens; its threads inherit the side CPUs
    try:
        out = prepare_out_dir(out_dir)
    except BaseException:
        placement.exit()
        raise
    clock = make_clock("real", opts.rate_hz, opts.spin_s)
    dt = clock.dt_s
    faults = FaultLog(role)
    estop = make_estop(faults)
    try:
        end = open_zenoh_end(role, cfg, faults=faults)
    except BaseException:
        placement.exit()
        raise
    try:
        if role == "master":
            station = build_master_station(profile, opts, dt, clock, end, cfg.session_id, faults, estop)
        else:
            station = build_slave_station(profile, opts, dt, clock, end, cfg.session_id, faults, estop)
    except BaseException:
        end.close()
        placement.exit()
        raise
    n_ticks = int(round(opts.duration_s * opts.rate_hz))
    master_st = station if role == "master" else None
    slave_st = station if role == "slave" else None
    try:
        spec = None
        if opts.mcap:  # the MCAP log of this station, written by its trace's writer process
            from exoframe.recording.session_record import mcap_spec

            spec = mcap_spec(out, profile, opts, master_st, slave_st, (faults,))
        trace = TraceWriter(n_ticks, master_st, slave_st, path=out / "trace.csv",
                            block_rows=max(1, min(BLOCK_ROWS, int(opts.rate_hz * 0.05))), mcap=spec)
    except BaseException:
        station.shutdown()
        end.close()
        placement.exit()
        raise
    # one more tick after a stop carries the e-stop flag across the link
    loop = TickLoop((station,), clock, n_ticks, world_ns=world_ns_of(master_st, slave_st), engage=master_st,
                    trace=trace, final_tick_on_stop=True,
                    source=master_st.device if master_st is not None else None,
                    realtime=realtime, placement=placement)

    def on_signal(signum, frame):  # noqa: ARG001
        name = signal.Signals(signum).name.lower()
        estop.trigger(name, clock.now())
        loop.request_stop(name)

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    # interruptible: a signal during the wait ends it at once (the loop then runs its one stop tick and leaves)
    peer = end.wait_for_peer(peer_timeout_s, should_stop=lambda: loop.stop_requested)
    if not peer and not loop.stop_requested:
        print(f"warning: no peer subscribed within {peer_timeout_s:g} s; running anyway (watchdogs hold the "
              "station safe)", file=sys.stderr)
    try:
        loop.run()
    finally:
        trace.flush()
        for s, h in old.items():
            signal.signal(s, h)
        if after_loop is not None:  # the caller's handlers again, in their shutdown phase (exoframe.runtime.signals)
            after_loop()
        link_stats = end.stats()
        end.close()
    trace.close()
    timing = loop.timing_summary()
    summary = {"role": role, "profile": profile.name, "plugins": plugin_names(master_st, slave_st),
               "ticks": loop.ticks_done, "rate_hz": opts.rate_hz, "clock": "real", "wall_time_s": loop.wall_s,
               **timing, "faults": faults.to_list(), "peer_found": peer,
               "stopped_early": loop.stop_reason or None, "link": link_stats}
    if role == "slave":
        summary.update(tracking_metrics(trace.rows(), trace.index))
        # the master's send times put on this clock by the link's round-trip clock offset (two processes'
        # clocks share no epoch)
        summary["end_to_end"] = end_to_end_metrics(trace.rows(), trace.index, dt, one_clock=False,
                                                   clock_offset_s=link_stats.get("clock_offset_s"))
    else:
        summary["haptic_round_trip_ms"] = station.haptic_round_trip_ms()
    from exoframe.runtime.station_report import write_station_report

    write_station_report(out, summary, trace, role, master_st)  # report.md and this side's plot, as in process
    write_station_summary(out, summary)
    print(f"{role}: {loop.ticks_done} ticks, deadline misses {timing['deadline_misses']}, faults "
          f"{len(faults.faults)}; report written to {out.resolve()}")
    return 0 if not loop.stop_reason else 130


def write_station_summary(out_dir: str | Path, summary: dict) -> Path:
    """Write a station's ``summary.json`` into ``out_dir`` atomically, non-finite numbers as null."""
    return write_json_atomic(Path(out_dir) / "summary.json", summary)
