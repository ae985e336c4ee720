"""The run's real-time flags (``--realtime``, ``--realtime-priority``, ``--loop-cpu``, ``--side-cpus``,
``--no-mlock``) and how they combine with the profile's ``[realtime]`` table: a flag given wins, else the
profile's field, else the default (:class:`~exoframe.realtime_config.RealtimeConfig`)."""

from __future__ import annotations

from exoframe.runtime.realtime import check_mode


def add_realtime_args(p, placement_only: bool = False) -> None:
    """Register the flags on parser ``p`` (``placement_only``: just ``--loop-cpu``, for ``exoframe bench``)."""
    p.add_argument("--loop-cpu", type=int, default=None, metavar="N",
                   help="put the loop's thread on CPU N and every side process (trace writer, view, motor "
                        "simulator) on the others (default: the profile's [realtime] loop_cpu, else not placed)")
    if placement_only:
        return
    p.add_argument("--side-cpus", default=None, metavar="LIST",
                   help="the side processes' CPUs, e.g. '0' or '0,2-3' (default: every CPU but --loop-cpu)")
    p.add_argument("--no-mlock", action="store_true", default=None,
                   help="do not lock memory (mlockall) on the real clock")


def realtime_options(args, profile) -> dict:
    """The :class:`~exoframe.runtime.session.RunOptions` fields from the flags over ``profile.realtime``."""
    from exoframe.exceptions import ConfigError
    from exoframe.runtime.placement import parse_cpu_list

    rt = profile.realtime
    mode = args.realtime if getattr(args, "realtime", None) is not None else rt.mode
    prio = args.realtime_priority if getattr(args, "realtime_priority", None) is not None else rt.priority
    check_mode(mode, prio)
    loop_cpu = args.loop_cpu if getattr(args, "loop_cpu", None) is not None else rt.loop_cpu
    if loop_cpu is not None and loop_cpu < 0:
        raise ConfigError(f"--loop-cpu {loop_cpu}: a CPU number >= 0")
    side = parse_cpu_list(getattr(args, "side_cpus", None))
    if side is None and rt.side_cpus is not None:
        side = tuple(rt.side_cpus)
    if side is not None and loop_cpu is None:
        raise ConfigError("--side-cpus needs --loop-cpu N (or loop_cpu in the profile's [realtime] table)")
    mlock = rt.mlock if getattr(args, "no_mlock", None) is None else not args.no_mlock
    return {"realtime": mode, "realtime_priority": prio, "loop_cpu": loop_cpu, "side_cpus": side, "mlock": mlock,
            "gc_freeze": rt.gc_freeze}
