"""``exoframe run``: one teleoperation session, in-process (both stations) or one station of a networked run."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from exoframe.cli.common import add_profile_args, parse_json_table
from exoframe.cli.realtime_args import add_realtime_args, realtime_options
from exoframe.exceptions import ConfigError
from exoframe.runtime.realtime import DEFAULT_PRIORITY
from exoframe.tick_time import format_tick_time

#: the longest session ``exoframe run`` accepts, s (24 h)
MAX_DURATION_S = 24 * 3600.0
#: the largest in-process link latency ``exoframe run`` accepts, ticks
MAX_LINK_DELAY_TICKS = 10_000


def add_parser(subparsers) -> None:
    """Register ``exoframe run`` and its options on ``subparsers``."""
    p = subparsers.add_parser("run", help="run a teleoperation session; writes summary.json, trace.csv, plots")
    add_profile_args(p)
    p.add_argument("--master", help="master device plugin (default: the profile's)")
    p.add_argument("--slave", help="slave robot plugin (default: the profile's)")
    p.add_argument("--mapping", help="mapping plugin (default: the profile's)")
    p.add_argument("--feedback", help="feedback strategy plugin (default: the profile's)")
    for k in ("master", "slave", "mapping", "feedback"):
        p.add_argument(f"--{k}-config", help=f"JSON object replacing the {k} plugin's config table")
    p.add_argument("--scene", help="slave scene: a preset name (e.g. 'wall') or a JSON object (default: profile's)")
    p.add_argument("--device-seed", type=int, default=None,
                   help="simulated master: the as-built device's seed (default: the profile's [device] seed)")
    p.add_argument("--duration", type=float, default=10.0,
                   help="session length, s (default 10; allowed: one tick, 1/--rate, to 86400 s = 24 h)")
    p.add_argument("--rate", type=float, default=500.0, help="tick rate, Hz (default 500)")
    p.add_argument("--clock", choices=("sim", "real"), default="sim", help="sim: exact dt, faster than real time")
    p.add_argument("--spin-us", type=float, default=500.0,
                   help="real clock: busy-spin this long before each deadline after sleeping, us (default 500; "
                        "the period or more: a busy wait that never sleeps, steadier on a VM, one core at 100 %%)")
    p.add_argument("--realtime", choices=("auto", "require", "off"), default=None,
                   help="real clock: the loop's thread on SCHED_FIFO (auto: where allowed, else normal scheduling, "
                        "said in summary.json; require: do not start without it, nor without the CPU placement "
                        "asked; off: normal) (default: the profile's [realtime] mode, else auto)")
    p.add_argument("--realtime-priority", type=int, default=None, metavar="1-99",
                   help=f"its SCHED_FIFO priority (default {DEFAULT_PRIORITY})")
    add_realtime_args(p)
    p.add_argument("--out", default="runs/latest", help="output directory (default runs/latest)")
    p.add_argument("--link-delay-ticks", type=int, default=0,
                   help=f"in-process link latency, ticks (default 0; allowed: 0..{MAX_LINK_DELAY_TICKS})")
    p.add_argument("--passivity", choices=("on", "off"), default=None,
                   help="the time-domain passivity layer on the force path (default: the profile's "
                        "[safety.passivity], on)")
    p.add_argument("--role", choices=("both", "master", "slave"), default="both",
                   help="both stations in-process (default), or one station of a networked run")
    p.add_argument("--link", choices=("inprocess", "zenoh"), default="inprocess", help="link between stations")
    p.add_argument("--listen", action="append", default=None,
                   help="zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447")
    p.add_argument("--connect", action="append", default=None, help="zenoh endpoint to connect to")
    p.add_argument("--session", default="exoframe", help="session name (zenoh key prefix)")
    p.add_argument("--link-config", default=None, help="link security/config file (see docs/networking.md)")
    p.add_argument("--insecure", action="store_true", help="allow plain TCP without authentication (warns)")
    p.add_argument("--peer-timeout", type=float, default=10.0, help="networked: wait this long for the peer, s")
    p.add_argument("--view", nargs="?", type=int, const=8080, default=None, metavar="PORT",
                   help="serve a live 3-D view of the session on http://127.0.0.1:PORT (default 8080; 0: any free "
                        "port); its only control is an e-stop button")
    p.add_argument("--view-host", default=None, metavar="ADDRESS",
                   help="bind the view to ADDRESS instead of 127.0.0.1 (warns: anyone who reaches it sees the "
                        "session and can e-stop it)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--no-record", action="store_true", help="do not write the MCAP log DIR/run.mcap")
    from exoframe.cli.collect import add_episode_args

    add_episode_args(p)
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help="on an error, show the full traceback (same as `exoframe --debug run ...`)")
    p.set_defaults(func=run, exit_fast=True)  # its files written, its side processes reaped: no teardown


def _scene_arg(text):
    if text is None:
        return None
    if text.lstrip().startswith("{"):
        return parse_json_table(text, "--scene")
    return {"preset": text}


def check_spin_us(spin_us: float) -> None:
    """``--spin-us``: finite and >= 0 (a clear error otherwise)."""
    if not (math.isfinite(spin_us) and spin_us >= 0):
        raise ValueError(f"--spin-us must be a finite number >= 0 us (0: sleep only; the period or more: "
                         f"a busy wait), got {spin_us}")


def check_duration(duration_s: float, rate_hz: float) -> None:
    """``--duration``: finite, at least one tick at ``rate_hz`` and at most :data:`MAX_DURATION_S`."""
    allowed = f"allowed: one tick (1/--rate s) to {MAX_DURATION_S:g} s (24 h)"
    if not (math.isfinite(duration_s) and 0 < duration_s <= MAX_DURATION_S):
        raise ConfigError(f"--duration must be a number of seconds > 0 and <= {MAX_DURATION_S:g}, got "
                          f"{duration_s:g}; {allowed}")
    if math.isfinite(rate_hz) and rate_hz > 0 and duration_s * rate_hz < 1.0 - 1e-9:
        raise ConfigError(f"--duration {duration_s:g} s is shorter than one tick at {rate_hz:g} Hz "
                          f"({1.0 / rate_hz:g} s); {allowed}")


def check_link_delay_ticks(ticks: int) -> None:
    """``--link-delay-ticks``: a whole number of ticks in 0..:data:`MAX_LINK_DELAY_TICKS`."""
    if not 0 <= ticks <= MAX_LINK_DELAY_TICKS:
        raise ConfigError(f"--link-delay-ticks must be a whole number of ticks, got {ticks}; allowed: "
                          f"0..{MAX_LINK_DELAY_TICKS}")


def run(args) -> int:
    """Run a teleoperation session from the parsed arguments and write its outputs.

    The arguments are checked, then the profile loaded, then the output directory created, proven writable
    and cleared of a previous run's files, all before any plugin is built or any motor enabled.
    """
    from exoframe.runtime.signals import RunSignals

    signals = RunSignals().install()  # before anything is checked or built (exoframe.runtime.signals)
    try:
        return _run(args, signals)
    finally:
        signals.restore()


def _run(args, signals) -> int:
    from exoframe.cli import collect
    from exoframe.profile import load_profile
    from exoframe.runtime.outputs import prepare_out_dir
    from exoframe.runtime.signals import checkpoint

    checkpoint("args")
    plan = collect.prepare(args)  # --episodes: the session's length from the plan
    check_spin_us(args.spin_us)
    check_duration(args.duration, args.rate)
    check_link_delay_ticks(args.link_delay_ticks)
    view_port, view_host = _view_args(args)
    profile = load_profile(args.profile, args.profiles_dir)
    checkpoint("profile")
    if getattr(args, "device_seed", None) is not None:  # exoframe.exo.device_config
        from exoframe.profile import with_device_seed

        profile = with_device_seed(profile, args.device_seed)
    rt_opts = realtime_options(args, profile)
    if args.passivity is not None:
        from exoframe.control.passivity import with_passivity

        profile = with_passivity(profile, args.passivity == "on")
    prepare_out_dir(args.out)
    checkpoint("out_dir")
    if args.role != "both" or args.link != "inprocess":
        return _run_built(args, signals, profile, plan, rt_opts, view_port, view_host, None)
    from exoframe.runtime.plot_process import PlotProcess

    plots = PlotProcess()  # imports matplotlib while this process loads the kernels and builds the session
    try:
        return _run_built(args, signals, profile, plan, rt_opts, view_port, view_host, plots)
    finally:
        plots.close()


def _run_built(args, signals, profile, plan, rt_opts, view_port, view_host, plots) -> int:
    """Build the session, run it, write its outputs (``plots``: the started plot process, or None)."""
    from exoframe.cli import collect
    from exoframe.runtime import RunOptions
    from exoframe.runtime.signals import checkpoint

    opts = RunOptions(master=args.master, slave=args.slave, mapping=args.mapping, feedback=args.feedback,
                      master_config=parse_json_table(args.master_config, "--master-config"),
                      slave_config=parse_json_table(args.slave_config, "--slave-config"),
                      mapping_config=parse_json_table(args.mapping_config, "--mapping-config"),
                      feedback_config=parse_json_table(args.feedback_config, "--feedback-config"),
                      scene=_scene_arg(args.scene), duration_s=args.duration, rate_hz=args.rate, clock=args.clock,
                      spin_s=args.spin_us * 1e-6, out_dir=args.out, link_delay_ticks=args.link_delay_ticks,
                      mcap=not getattr(args, "no_record", False), extras=collect.extras(plan, args.task), **rt_opts)
    if args.role != "both" or args.link != "inprocess":
        return _run_networked(profile, opts, args, signals)
    from exoframe.cli.progress import ProgressBar
    from exoframe.hooks import plugin_manager
    from exoframe.runtime import build_session

    pm = plugin_manager()
    session = build_session(profile, opts, on_fault=lambda f: pm.hook.exoframe_fault(fault=f))
    out = Path(args.out)
    signals.running(session)  # Ctrl-C / SIGTERM from here: e-stop, then a clean stop
    episodes = collect.attach(session, profile, plan)
    pm.hook.exoframe_session_start(info={"profile": profile.name, "plugins": session.plugin_names,
                                         "rate_hz": args.rate, "clock": args.clock, "out": str(out)})
    print(f"running {profile.name}: {session.plugin_names['master']} -> {session.plugin_names['slave']}, "
          f"{args.duration:g} s at {args.rate:g} Hz ({args.clock} clock); space or Ctrl-C e-stops", flush=True)
    bar = ProgressBar(f"run {profile.name}", force=False) if not args.quiet else None
    from exoframe.cli.estop_key import EstopKeyListener

    def on_key() -> None:
        session.estop.trigger("key", session.clock.now())

    def on_view_estop() -> None:  # the page's button: the same e-stop path as the key, source "view"
        session.estop.trigger("view", session.clock.now())

    view = None
    try:
        if view_port is not None:
            from exoframe.view.episode_buttons import view_actions
            from exoframe.view.live import LiveView

            view = LiveView(session, on_view_estop, port=view_port, host=view_host,
                            actions=view_actions(episodes)).start()
            print(f"view: {view.url} (its only control is the e-stop)", flush=True)
        wants = bool(pm.hook.exoframe_telemetry.get_hookimpls())
        if episodes is not None:
            print(f"{plan.episodes} episodes of {plan.episode_s:g} s, {plan.reset_s:g} s resets: {collect.KEYS_HELP}",
                  flush=True)
        with EstopKeyListener(on_key, actions=episodes.keys() if episodes is not None else None):
            session.run(progress=bar, telemetry=(lambda t, i, v: pm.hook.exoframe_telemetry(t_s=t, tick=i, values=v))
                        if wants else None, after_tick=view.after_tick if view is not None else None,
                        before_tick=episodes.before_tick if episodes is not None else None)
        if episodes is not None:
            episodes.close(session.clock.now())
    finally:
        if bar is not None:
            bar.close()
        signals.shutdown()  # a signal from here lets the outputs finish (exoframe.runtime.signals)
        if view is not None:
            view.stop(out)  # the last picture goes with the report as view.png when a browser shows it
    checkpoint("shutdown")
    summary = session.write_outputs(out, plots=plots)
    pm.hook.exoframe_session_stop(summary=summary)
    rms = summary.get("tracking_rms_m")
    print(f"ticks {summary['ticks']} at {summary['rate_hz']:g} Hz ({summary['clock']} clock), wall "
          f"{summary['wall_time_s']:.2f} s; tick compute ({summary['tick_compute_basis']} time) p50 "
          f"{summary['tick_compute_us']['p50']:.0f} us, "
          f"p99 {summary['tick_compute_us']['p99']:.0f} us; deadline misses {summary['deadline_misses']}")
    from exoframe.runtime.report import placement_line

    sched = summary.get("scheduling", {})
    if summary["clock"] == "real":
        prio = f" priority {sched['priority']}" if sched.get("priority") else ""
        print(f"loop thread: {sched.get('policy')}{prio}" + (f" ({sched['why']})" if sched.get("why") else ""))
    pl = summary.get("placement") or {}
    if pl.get("loop_cpu") is not None or (pl.get("why") and pl.get("why") != "no loop CPU asked (--loop-cpu N)"):
        print(placement_line(summary)[2:])
    if rms is not None:
        print(f"tracking RMS {rms * 1e3:.3f} mm, max {summary['tracking_max_m'] * 1e3:.3f} mm; "
              f"faults {len(summary['faults'])}")
    for f in summary["faults"][:5]:
        print(f"  fault t={format_tick_time(f['t_s'], summary['rate_hz'])} s {f['station']} {f['source']} "
              f"{f['code']}: {f['message']}", file=sys.stderr)
    for e in summary.get("events", []):  # a device's warnings (e.g. a CAN bus's error-frame rate)
        if e["kind"] not in ("arm_length", "device_diagnostics"):
            print(f"warning: {e.get('text', e['kind'])}", file=sys.stderr)
    for r in summary.get("recording_failed", []):
        print(f"error: recording_failed: writing {r['file']} failed: [{r['errno_name'] or r['errno']}] "
              f"{r['error']}", file=sys.stderr)
    print(f"report written to {out.resolve()}")
    if summary.get("recording_failed"):
        return 1
    return 0 if not session.stop_reason else 130


def _view_args(args) -> tuple[int | None, str]:
    """``--view [PORT]`` and ``--view-host``: the port (None: no view) and the address to bind (loopback unless
    given explicitly, with a warning)."""
    from exoframe.view.live import LOOPBACK, check_port

    port, host = getattr(args, "view", None), getattr(args, "view_host", None)
    if port is None:
        if host is not None:
            raise ValueError("--view-host needs --view [PORT]")
        return None, LOOPBACK
    check_port(port)
    if args.role != "both" or args.link != "inprocess":
        raise ValueError("--view shows an in-process run (--role both --link inprocess); a networked station "
                         "has no view yet")
    from exoframe.view.access import check_port_free

    check_port_free(host or LOOPBACK, port)  # a taken port: an error naming it, before anything is built
    if host is None:
        return port, LOOPBACK
    if host != LOOPBACK:
        print(f"warning: the view binds {host}: anyone who can reach it and has the printed URL (its token) sees "
              f"the session and can e-stop it", file=sys.stderr)
    return port, host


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


def _run_networked(profile, opts, args, signals=None) -> int:
    """``--role master|slave --link zenoh``: this process runs one station."""
    from dataclasses import replace

    from exoframe.runtime.networked import run_networked

    if args.link != "zenoh" or args.role == "both":
        raise ValueError("--role master|slave needs --link zenoh (and --link zenoh needs --role master|slave)")
    if args.clock != "real":
        print("note: a networked station always runs on the real clock", file=sys.stderr)
    opts = replace(opts, clock="real")
    return run_networked(profile, opts, args.role, link_config_from_args(args, profile), args.out,
                         float(getattr(args, "peer_timeout", 10.0) or 10.0),
                         after_loop=signals.shutdown if signals is not None else None)
