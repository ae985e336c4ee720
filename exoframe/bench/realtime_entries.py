"""The real-time entries of ``exoframe bench`` (issue 32): their flags and how they run, kept apart from the
command's own module: ``side_costs`` (:mod:`exoframe.bench.side_costs`), ``paced_placement``
(:mod:`exoframe.bench.paced_placement`) and ``--loop-cpu`` for the paced runs."""

from __future__ import annotations

#: the defaults of a full bench (``--paced-seconds`` at least :data:`FULL_S`); a short one skips both entries
SIDE_TICKS, PLACEMENT_S, FULL_S = 3000, 20.0, 10.0


def add_args(p) -> None:
    """``--loop-cpu``, ``--side-cost-ticks``, ``--side-cost-rounds``, ``--side-feature``, ``--placement-seconds``."""
    from exoframe.bench.side_costs import FEATURES

    p.add_argument("--loop-cpu", type=int, default=None, metavar="N",
                   help="the paced runs' loop thread on CPU N, the side processes on the others (as `run`); also "
                        "the placed arm of paced_placement (default there: the last CPU)")
    p.add_argument("--side-cost-ticks", type=int, default=None,
                   help="paced 1 kHz ticks per arm of each side feature's on/off cost in loop-thread CPU time "
                        f"(side_costs; 0: skip; default {SIDE_TICKS} when --paced-seconds >= {FULL_S:g}, else 0)")
    p.add_argument("--side-cost-rounds", type=int, default=3, help="interleaved off/on rounds per feature (default 3)")
    p.add_argument("--side-feature", action="append", default=None, choices=FEATURES,
                   help="side features to cost (repeatable; default all)")
    p.add_argument("--placement-seconds", type=float, default=None,
                   help="each arm of the paced run with recording and view, placed vs unplaced, alternating "
                        f"twice (paced_placement; 0: skip; default {PLACEMENT_S:g} when --paced-seconds >= "
                        f"{FULL_S:g}, else 0)")


def measure(args, profile, out: dict) -> None:
    """Add ``side_costs`` and ``paced_placement`` to the bench's result ``out`` as ``args`` ask."""
    full = args.paced_seconds >= FULL_S
    ticks = args.side_cost_ticks if args.side_cost_ticks is not None else (SIDE_TICKS if full else 0)
    seconds = args.placement_seconds if args.placement_seconds is not None else (PLACEMENT_S if full else 0.0)
    if ticks < 0 or seconds < 0:
        raise ValueError("--side-cost-ticks and --placement-seconds are >= 0 (0: skip)")
    if ticks > 0:
        from exoframe.bench.side_costs import FEATURES, bench_side_costs

        out["side_costs"] = bench_side_costs(profile, ticks, args.side_cost_rounds,
                                             tuple(args.side_feature or FEATURES), args.loop_cpu)
    if seconds > 0:
        from exoframe.bench.paced_placement import bench_paced_placement

        out["paced_placement"] = bench_paced_placement(profile, seconds, 2, args.loop_cpu)


def print_text(out: dict) -> None:
    """The human-readable lines of the two entries."""
    for feature, d in (out.get("side_costs") or {}).items():
        if "error" in d:
            print(f"side cost {feature:10s} not measured: {d['error']}")
            continue
        procs = "; ".join(f"{p['process']} {p['cpu_us_per_tick']:.0f} us/tick ({100 * p['core_share']:.1f} % of a "
                          f"core)" for p in d["side_processes_on"]) or "no side process"
        print(f"side cost {feature:10s} loop-thread CPU on/off {d['loop_cpu_ratio']:.3f} ({d['loop_cpu_us_on']:.1f} "
              f"vs {d['loop_cpu_us_off']:.1f} us/tick, median of {d['rounds']} interleaved rounds; each tick's minimum "
              f"over the rounds: {d['loop_cpu_replay_min_ratio']:.3f}, {d['loop_cpu_replay_min_us_on']:.1f} vs "
              f"{d['loop_cpu_replay_min_us_off']:.1f} us/tick); {procs}")
    pp = out.get("paced_placement")
    if pp and "unavailable" not in pp:
        for arm in ("placed", "unplaced"):
            a = pp[arm]
            print(f"paced 1 kHz, recording + view, {arm:8s}" + (f" (loop on CPU {pp['loop_cpu']})" if arm == "placed"
                                                               else "") +
                  f": misses {100 * a['miss_fraction']:.3f} %, empty loop {100 * a['empty_loop_miss_fraction']:.3f} "
                  f"%, excess {100 * a['excess_miss_fraction']:.3f} % of {a['ticks']} ticks")
