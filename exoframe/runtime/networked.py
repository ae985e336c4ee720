"""One station of a networked run: ``exoframe run --role master|slave --link zenoh``.

Each process builds only its own station (a station never imports the other side's plugins), opens its end
of the Zenoh link, waits for the peer, then ticks on the real clock. Each side writes its own ``summary.json``
(with the link health) and ``trace.csv``.
"""

from __future__ import annotations

import json
import signal
import sys
import time
from pathlib import Path

import numpy as np

from exoframe.clock import make_clock
from exoframe.runtime.trace import Recorder, vector_columns
from exoframe.runtime.tick_stats import TickStats


def link_config_from_args(args, profile):
    """The :class:`~exoframe.link.zenoh_config.ZenohLinkConfig` from CLI flags (and the link config file)."""
    from exoframe.link.security import SecurityConfig, load_security
    from exoframe.link.zenoh_config import ZenohLinkConfig

    if args.link_config:
        security = load_security(args.link_config)
    elif args.insecure:
        security = SecurityConfig(mode="insecure")
    else:
        raise ValueError("a networked run needs --link-config FILE (TLS or user/password; see "
                         "`exoframe link make-certs`), or --insecure for plain TCP")
    return ZenohLinkConfig(session=args.session, listen=tuple(args.listen or ()), connect=tuple(args.connect or ()),
                           security=security)


class _StationTrace:
    """Per-station trace columns and how to fill them."""

    def __init__(self, role: str, station, capacity: int) -> None:
        self.role = role
        if role == "master":
            jn = station.exo.joint_names
            cols = (["t_s"] + vector_columns("q_h_", jn) + ["ee_h_x", "ee_h_y", "ee_h_z"]
                    + vector_columns("tau_h_", jn) + ["f_ref_x", "f_ref_y", "f_ref_z", "alpha", "feedback_ok",
                                                       "fault"])
        else:
            sn = station.slave.joint_names
            cols = (["t_s", "target_x", "target_y", "target_z"] + vector_columns("q_r_", sn)
                    + ["ee_r_x", "ee_r_y", "ee_r_z", "f_x", "f_y", "f_z", "engaged", "fault"])
        self.rec = Recorder(cols, capacity)

    def record(self, station, t: float) -> None:
        row = self.rec.row
        row[0] = t
        if self.role == "master":
            row[1:8] = station.state.q_rad
            row[8:11] = station.exo.ee_pos_m
            row[11:18] = station.tau_cmd
            row[18:21] = station.fin.f_ref_n
            row[21] = station.fout.alpha
            row[22] = 1.0 if station.feedback_ok else 0.0
            row[23] = 1.0 if station.faults.active else 0.0
        else:
            n = station.n
            row[1:4] = station.result.target_pos_m
            row[4:4 + n] = station.state.q_rad
            row[4 + n:7 + n] = station.state.ee_pos_m
            row[7 + n:10 + n] = station.state.wrench_n[:3]
            row[10 + n] = 1.0 if station.latched else 0.0
            row[11 + n] = 1.0 if station.faults.active else 0.0
        self.rec.advance()


def run_networked(profile, args) -> int:
    """Run one station (``args.role``) over the Zenoh link until ``--duration`` or a signal."""
    if args.link != "zenoh" or args.role == "both":
        raise ValueError("--role master|slave needs --link zenoh (and --link zenoh needs --role master|slave)")
    if args.clock != "real":
        print("note: a networked station always runs on the real clock", file=sys.stderr)
    from exoframe.link.zenoh_link import open_zenoh_end
    from exoframe.safety.faults import FaultLog
    from exoframe.runtime.build import RunOptions, build_master_station, build_slave_station, make_estop, plugin_names
    from exoframe.cli.common import parse_json_table

    cfg = link_config_from_args(args, profile)
    opts = RunOptions(master=args.master, slave=args.slave, mapping=args.mapping, feedback=args.feedback,
                      master_config=parse_json_table(args.master_config, "--master-config"),
                      slave_config=parse_json_table(args.slave_config, "--slave-config"),
                      mapping_config=parse_json_table(args.mapping_config, "--mapping-config"),
                      feedback_config=parse_json_table(args.feedback_config, "--feedback-config"),
                      duration_s=args.duration, rate_hz=args.rate, clock="real", out_dir=args.out)
    clock = make_clock("real", args.rate, args.spin_us * 1e-6)
    dt = clock.dt_s
    role = args.role
    faults = FaultLog(role)
    estop = make_estop(faults)
    end = open_zenoh_end(role, cfg)
    try:
        if role == "master":
            station = build_master_station(profile, opts, dt, clock, end, cfg.session_id, faults, estop)
        else:
            station = build_slave_station(profile, opts, dt, clock, end, cfg.session_id, faults, estop)
    except BaseException:
        end.close()
        raise
    n_ticks = int(round(args.duration * args.rate))
    trace = _StationTrace(role, station, n_ticks)
    stats = TickStats(n_ticks, dt)
    stop = {"reason": ""}

    def on_signal(signum, frame):  # noqa: ARG001
        name = signal.Signals(signum).name.lower()
        estop.trigger(name, clock.now())
        stop["reason"] = name

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    peer_timeout = float(getattr(args, "peer_timeout", 10.0) or 10.0)
    peer = end.wait_for_peer(peer_timeout)
    if not peer:
        print(f"warning: no peer subscribed within {peer_timeout:g} s; running anyway (watchdogs hold the "
              "station safe)", file=sys.stderr)
    wall0 = time.perf_counter()
    ticks = 0
    try:
        clock.start()
        station.start(clock.now())
        if role == "master":
            station.engage()
        t = clock.now()
        late = 0.0
        for i in range(n_ticks):
            if stop["reason"]:
                # one more tick carries the e-stop across the link, then stop
                station.tick(t)
                break
            c0 = time.perf_counter_ns()
            station.tick(t)
            c1 = time.perf_counter_ns()
            stats.record((c1 - c0) * 1e-3, late * 1e6)
            trace.record(station, t)
            ticks = i + 1
            late = clock.wait_next()
            t = clock.now()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        station.shutdown()
        link_stats = end.stats()
        end.close()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    trace.rec.write_csv(out / "trace.csv")
    ts = stats.summary()
    summary = {"role": role, "profile": profile.name, "plugins": plugin_names(station if role == "master" else None,
                                                                              station if role == "slave" else None),
               "ticks": ticks, "rate_hz": args.rate, "clock": "real", "wall_time_s": time.perf_counter() - wall0,
               "deadline_misses": ts["deadline_misses"], "tick_compute_us": ts["compute_us"],
               "tick_lateness_us": ts["lateness_us"], "faults": faults.to_list(), "peer_found": peer,
               "stopped_early": stop["reason"] or None, "link": link_stats}
    if role == "slave":
        rows = trace.rec.rows()
        idx = trace.rec.index
        eng = rows[:, idx["engaged"]] > 0.5
        if eng.any():
            err = np.linalg.norm(rows[eng][:, idx["ee_r_x"]: idx["ee_r_x"] + 3]
                                 - rows[eng][:, idx["target_x"]: idx["target_x"] + 3], axis=1)
            summary["tracking_rms_m"] = float(np.sqrt(np.mean(err ** 2)))
            summary["tracking_max_m"] = float(err.max())
        else:
            summary["tracking_rms_m"] = summary["tracking_max_m"] = None
        summary["engaged_ticks"] = int(eng.sum())
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    print(f"{role}: {ticks} ticks, deadline misses {ts['deadline_misses']}, faults {len(faults.faults)}; "
          f"report written to {out.resolve()}")
    return 0 if not stop["reason"] else 130
