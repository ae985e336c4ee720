"""``exoframe bench``: tick cost back-to-back and paced, plus every subsystem's benchmark."""

from __future__ import annotations

import contextlib
import json
import os
import sys

from exoframe.cli.common import DEFAULT_PROFILE


def add_parser(subparsers) -> None:
    """Add ``exoframe bench``."""
    p = subparsers.add_parser("bench", help="benchmark the teleop tick (medians and p99), not a test")
    p.add_argument("--profile", default=DEFAULT_PROFILE)
    p.add_argument("--profiles-dir", default=None)
    p.add_argument("--ticks", type=int, default=5000, help="back-to-back ticks (default 5000)")
    p.add_argument("--paced-seconds", type=float, default=60.0,
                   help="length of the 1 kHz paced run, s (0: skip); each paced run is preceded by an empty loop "
                        "as long, the machine's own floor (host_baseline)")
    p.add_argument("--paced-rate", type=float, default=1000.0, help="paced loop rate, Hz")
    p.add_argument("--paced-wait", choices=("hybrid", "busy", "both"), default="both",
                   help="the paced run's wait: sleep then spin 0.5 ms (hybrid, the default clock), a busy wait "
                        "that never sleeps, or both one after the other (default)")
    p.add_argument("--subsystem-n", type=int, default=5000, help="iterations per subsystem benchmark")
    p.add_argument("--only", action="append", default=None,
                   help="subsystems to include (the core's exo, feedback, safety, mappings, link, and any a plugin "
                        "adds, e.g. aimech); repeatable")
    p.add_argument("--no-subsystems", action="store_true")
    p.add_argument("--repeat", type=int, default=1,
                   help="rounds of the back-to-back tick and subsystem benchmarks, interleaved; each statistic is "
                        "then the median over the rounds, with its [min, max] as 'spread' (the paced run is once); "
                        "the rounds replay the same work, so each tick's minimum over them is also reported "
                        "('replay_min': its cost with the host's interference removed)")
    p.add_argument("--json", action="store_true", help="print JSON {total, stages, paced, ...}")
    p.add_argument("--cli", action="store_true",
                   help="only the commands' start-up as whole processes: 'exoframe --help' against a bare "
                        "interpreter and a sim-clock 'exoframe run' against its loop's wall_time_s (medians of "
                        "--cli-rounds interleaved rounds)")
    p.add_argument("--cli-rounds", type=int, default=3, help="rounds of --cli (default 3)")
    p.add_argument("--cli-duration", type=float, default=4.0, help="the --cli run's length, s (default 4)")
    from exoframe.bench.realtime_entries import add_args as add_realtime_args

    add_realtime_args(p)
    p.set_defaults(func=run)


_NO_SIM_IO = "   (also without the slave's command/read calls)"
_EXCLUDED = "   (excluded from total)"


def _fmt(d: dict, note: str = "") -> str:
    text = f"p50 {d['p50_us']:8.1f} us   p99 {d['p99_us']:8.1f} us"
    sp = d.get("spread")
    if sp:  # repeated rounds: the medians above, the rounds' range here
        text += (f"   (rounds: p50 {sp['p50_us'][0]:.1f}-{sp['p50_us'][1]:.1f}, "
                 f"p99 {sp['p99_us'][0]:.1f}-{sp['p99_us'][1]:.1f})")
    text += note
    rm = d.get("replay_min")
    if rm and "error" not in rm:  # each sample's minimum over identical replays: interference removed
        text += f"\n{'':19s}min over {rm['replays']} replays: p50 {rm['p50_us']:8.1f} us   p99 {rm['p99_us']:8.1f} us"
    elif rm:
        text += f"\n{'':19s}no replay minimum: {rm['error']}"
    return text


def run(args) -> int:
    """Run the benchmarks ``args`` ask for and print them (``--json``: one JSON document); exit code."""
    from exoframe.profile import load_profile

    if args.ticks < 200:
        raise ValueError(f"--ticks {args.ticks}: at least 200 (the first 10 % are warm-up)")
    if not 1 <= args.repeat <= 100:
        raise ValueError(f"--repeat {args.repeat}: allowed 1..100 rounds")
    if getattr(args, "cli", False):
        return _run_cli(args)
    profile = load_profile(args.profile, args.profiles_dir)
    from exoframe import progress

    with progress.shown(progress.wanted(args.json)):
        return _run(args, profile)


def _run_cli(args) -> int:
    """``--cli``: the commands' start-up figures (:mod:`exoframe.bench.cli_startup`)."""
    from exoframe.bench.cli_startup import bench_cli, format_cli

    if not 1 <= args.cli_rounds <= 50:
        raise ValueError(f"--cli-rounds {args.cli_rounds}: allowed 1..50 rounds")
    if not 0 < args.cli_duration <= 600:
        raise ValueError(f"--cli-duration {args.cli_duration:g}: allowed seconds in (0, 600]")
    from exoframe import progress

    with progress.shown(progress.wanted(args.json)):
        res = bench_cli(args.cli_rounds, args.cli_duration)
    print(json.dumps(res, indent=2) if args.json else format_cli(res))
    return 0


def _run(args, profile) -> int:
    if args.json:  # stdout carries only the JSON document: what libraries print (pybullet's C banner, viser's)
        with _stdout_to_stderr():  # goes to stderr while the benchmarks run
            out = _measure(args, profile)
        print(json.dumps(out, indent=2))
        return 0
    out = _measure(args, profile)
    _print_text(out)
    return 0


@contextlib.contextmanager
def _stdout_to_stderr():
    """Point file descriptor 1 (and ``sys.stdout``) at stderr for the block, at the descriptor level so C
    libraries' prints move too."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def _measure(args, profile) -> dict:
    """Run the benchmarks ``args`` ask for; the result document."""
    from exoframe import progress
    from exoframe.bench.rounds import combine_rounds
    from exoframe.bench.subsystems import run_subsystem_benches, selected_labels
    from exoframe.bench.teleop import bench_paced, bench_teleop, bench_wait_only

    n_sub = 0 if args.no_subsystems else len(selected_labels(args.only, profile))
    paced = [] if args.paced_seconds <= 0 else (
        (["paced (hybrid wait)"] if args.paced_wait in ("hybrid", "both") else [])
        + (["paced (busy wait)"] if args.paced_wait in ("busy", "both") else []) + ["empty loop"])
    progress.begin("bench", args.repeat * (1 + n_sub) + len(paced))
    ticks, subsystems = [], []
    for r in range(args.repeat):  # interleaved, so a noisy minute spreads over every benchmark
        tag = f"round {r + 1}/{args.repeat}: " if args.repeat > 1 else ""
        progress.step(f"{tag}teleop tick")
        ticks.append(bench_teleop(profile, args.ticks))
        if not args.no_subsystems:
            subsystems.append(run_subsystem_benches(args.subsystem_n, args.only, profile,
                                                    progress=lambda label, t=tag: progress.step(t + label)))
    res = combine_rounds(ticks)
    out = {"total": res["total"], "framework_only": res["framework_only"], "stages": res["stages"],
           "physics": res["physics"],
           "simulated_operator": res["simulated_operator"], "ticks": res["ticks"], "repeat": args.repeat}
    if args.repeat > 1:
        out["identical_replays"] = res.get("identical_replays")
        # each round's tick percentiles beside its physics step: the step is unchanged code, so it shows how
        # fast the shared machine ran in that round
        out["tick_rounds"] = [{"physics_p50_us": r["physics"]["p50_us"], "p50_us": r["total"]["p50_us"],
                               "p99_us": r["total"]["p99_us"]} for r in ticks]
    if args.paced_seconds > 0:
        if args.paced_wait in ("hybrid", "both"):
            progress.step("paced (hybrid wait)")
            out["paced"] = bench_paced(profile, args.paced_seconds, args.paced_rate, loop_cpu=args.loop_cpu)
        if args.paced_wait in ("busy", "both"):
            progress.step("paced (busy wait)")
            out["paced_busy_wait"] = bench_paced(profile, args.paced_seconds, args.paced_rate,
                                                 spin_s=1.0 / args.paced_rate, loop_cpu=args.loop_cpu)
        progress.step("empty loop")
        out["pacing_only"] = bench_wait_only(min(5.0, args.paced_seconds), args.paced_rate)
    progress.close()
    if subsystems:
        out["subsystems"] = combine_rounds(subsystems)
    from exoframe.bench.realtime_entries import measure as measure_realtime

    measure_realtime(args, profile, out)
    return out


def _print_text(out: dict) -> None:
    """The human-readable form of the result document."""
    res = out
    rounds = f", median of {out['repeat']} rounds" if out["repeat"] > 1 else ""
    print(f"teleop tick, back-to-back, sim clock ({res['ticks']} ticks{rounds}), excluding physics:")
    print(f"  total            {_fmt(res['total'])}")
    print(f"  framework only   {_fmt(res['framework_only'], _NO_SIM_IO)}")
    for name, d in res["stages"].items():
        print(f"  {name:16s} {_fmt(d)}")
    print(f"  physics step     {_fmt(res['physics'], _EXCLUDED)}")
    print(f"  sim. operator    {_fmt(res['simulated_operator'], _EXCLUDED)}")
    for key in ("paced", "paced_busy_wait"):
        if key not in out:
            continue
        pc = out[key]
        wait = "busy wait" if pc["busy_wait"] else f"sleep, then spin {pc['spin_us']:g} us"
        if pc.get("duty_max"):
            wait += f" (at most {100 * pc['duty_max']:.0f} % of a period on the CPU: clear of RT throttling)"
        print(f"paced at {pc['rate_hz']:g} Hz for {pc['seconds']:g} s ({pc['ticks']} ticks), real clock, {wait}, "
              f"loop thread {pc.get('loop_policy', 'normal')}:")
        print(f"  lateness         {_fmt(pc['lateness'])}")
        print(f"  tick compute     {_fmt(pc['total'])}")
        cause = ("" if pc.get("misses_from_cpu_wait") is None else
                 f"; {pc['misses_from_cpu_wait']} of them from waiting, runnable, for a CPU"
                 f" ({pc['cpu_wait_ms']:.1f} ms of waiting in all)")
        print(f"  deadline misses  {pc['deadline_misses']} ({100 * pc['miss_fraction']:.3f} %; the empty loop before "
              f"{100 * pc['empty_loop_miss_fraction']:.3f} %){cause}")
        print(f"  skipped          {pc['periods_skipped']} periods without a tick, in {pc['clock_misses']} stalls of "
              "over a period (the clock skips ahead instead of bursting)")
        print(f"  first tick       {pc['first_tick_us']:.0f} us (the slave latches the master's pose)")
        hb = pc["host_baseline"]
        print(f"  the machine alone: an empty loop just before ({hb['ticks']} ticks, {hb['loop_policy']}) started "
              f"{hb['periods_lost']} ticks ({100 * hb['fraction']:.3f} %) too late for this run's tick "
              f"({hb['compute_us']:.0f} us, {hb['wall_us']:.0f} us with the world); lateness p99 "
              f"{hb['lateness_us']['p99']:.0f} us, max {hb['lateness_us']['max']:.0f} us")
    if "pacing_only" in out:
        po = out["pacing_only"]
        print(f"  empty loop: hybrid wait {_fmt(po['hybrid_sleep_spin'])}; plain sleep {_fmt(po['plain_sleep'])}")
    subs = out.get("subsystems", {})
    if subs:
        from exoframe.cli.nested_text import nested_lines

        print("subsystems (each its own benchmark; times in us unless the key says otherwise):")
        for label, d in subs.items():
            print(f"  {label}:")
            for line in nested_lines(d, indent=4):
                print(line)
    from exoframe.bench.realtime_entries import print_text as print_realtime

    print_realtime(out)
