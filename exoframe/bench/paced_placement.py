"""``exoframe bench`` entry ``paced_placement``: the paced 1 kHz run with recording and the live view on, with the
CPU placement (``--loop-cpu N``: the loop thread on CPU N, the writer and the view's process on the others) and
without it, alternating; each arm's deadline misses beside the misses of an empty loop run just before it on the
same clock, scheduling and CPU (:mod:`exoframe.bench.host_baseline`).

The excess of a run's ``miss_fraction`` over its own ``empty_loop_miss_fraction`` is what the code and its side
processes add to what the machine alone loses at that minute; the goal (issue 32) is at most 0.05 % of ticks
with placement.
"""

from __future__ import annotations

import os
import statistics
import tempfile

from exoframe.bench.host_baseline import host_baseline
from exoframe.bench.host_baseline import summarise as summarise_baseline
from exoframe.clock import DEFAULT_SPIN_S
from exoframe.runtime.placement import on_loop_cpu


def default_loop_cpu() -> int | None:
    """The last CPU of this process (None with only one: nothing to place)."""
    cpus = sorted(os.sched_getaffinity(0))
    return cpus[-1] if len(cpus) > 1 else None


def paced_arm(profile, seconds: float, loop_cpu: int | None, rate_hz: float = 1000.0, view: bool = True) -> dict:
    """One paced run with recording (and ``view``) on, placed on ``loop_cpu`` (None: unplaced), after an empty
    loop as long on the same CPU."""
    from exoframe.runtime import RunOptions, build_session

    ticks = max(1, int(seconds * rate_hz))
    with tempfile.TemporaryDirectory() as tmp:
        s = build_session(profile, RunOptions(duration_s=ticks / rate_hz, rate_hz=rate_hz, clock="real",
                                              spin_s=DEFAULT_SPIN_S, out_dir=tmp, mcap=True, loop_cpu=loop_cpu))
        with on_loop_cpu(s.loop.placement):  # the empty loop on the CPU the run's loop will have
            base = host_baseline(seconds, rate_hz, DEFAULT_SPIN_S, "auto")
        live = None
        if view:
            from exoframe.view.live import LiveView

            live = LiveView(s, lambda: None, port=0).start()
        try:
            s.run(after_tick=live.after_tick if live is not None else None)
        finally:
            if live is not None:
                live.stop()
            s.trace.close()
        ts = s.loop.stats.summary()
        k = max(1, s.ticks_done)
        world_p50 = float(statistics.median(s.loop.world_us[:k])) if k else 0.0
        hb = summarise_baseline(base, ts["compute_us"]["p50"], ts["compute_us"]["p50"] + world_p50)
    miss = ts["deadline_misses"] / k
    return {"loop_cpu": s.loop.placement_info.get("loop_cpu"), "ticks": s.ticks_done,
            "deadline_misses": ts["deadline_misses"], "miss_fraction": miss,
            "empty_loop_miss_fraction": hb["fraction"], "excess_miss_fraction": miss - hb["fraction"],
            "lateness_p99_us": ts["lateness_us"]["p99"], "empty_loop_lateness_p99_us": hb["lateness_us"]["p99"],
            "tick_compute_p50_us": ts["compute_us"]["p50"], "loop_policy": s.loop.scheduling["policy"],
            "view": view}


def bench_paced_placement(profile, seconds: float = 20.0, rounds: int = 2, loop_cpu: int | None = None,
                          rate_hz: float = 1000.0, view: bool = True) -> dict:
    """``rounds`` of (placed, unplaced), alternating; per arm the rounds and their sums."""
    cpu = default_loop_cpu() if loop_cpu is None else loop_cpu
    if cpu is None:
        return {"unavailable": "one CPU: nothing to place"}
    arms: dict = {"placed": [], "unplaced": []}
    for _ in range(max(1, int(rounds))):
        arms["placed"].append(paced_arm(profile, seconds, cpu, rate_hz, view))
        arms["unplaced"].append(paced_arm(profile, seconds, None, rate_hz, view))
    out: dict = {"loop_cpu": cpu, "seconds": seconds, "rate_hz": rate_hz, "recording": True, "view": view}
    for arm, rs in arms.items():
        ticks = sum(r["ticks"] for r in rs)
        misses = sum(r["deadline_misses"] for r in rs)
        empty = sum(r["empty_loop_miss_fraction"] * r["ticks"] for r in rs)
        out[arm] = {"miss_fraction": misses / max(1, ticks), "empty_loop_miss_fraction": empty / max(1, ticks),
                    "excess_miss_fraction": (misses - empty) / max(1, ticks), "ticks": ticks,
                    "deadline_misses": misses, "rounds": rs}
    return out
