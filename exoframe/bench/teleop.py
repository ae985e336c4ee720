"""``exoframe bench``: the teleop tick's cost, per stage and in total, back-to-back and paced at 1 kHz.

A benchmark, not a test: numbers are reported (median, p99), never asserted. The physics step (pybullet) is
timed separately and excluded from the tick total, as it stands in for the real robot.
"""

from __future__ import annotations

import time

import numpy as np

from exoframe.bench.cpu_wait import CpuWaitProbe
from exoframe.bench.host_baseline import host_baseline
from exoframe.bench.host_baseline import summarise as summarise_baseline
from exoframe.bench.replay import DIGEST_KEY, SAMPLES_KEY, digest
from exoframe.clock import DEFAULT_SPIN_S
from exoframe.runtime.master import STAGES as MASTER_STAGES
from exoframe.runtime.placement import on_loop_cpu
from exoframe.runtime.slave import STAGES as SLAVE_STAGES


def _pct(x: np.ndarray, keep: bool = False) -> dict:
    """p50/p99/max of ``x`` (µs); ``keep``: also the samples, for a replay minimum over rounds."""
    if x.size == 0:
        return {"p50_us": 0.0, "p99_us": 0.0, "max_us": 0.0}
    p50, p99 = np.percentile(x, [50, 99])
    out = {"p50_us": float(p50), "p99_us": float(p99), "max_us": float(x.max())}
    if keep:
        out[SAMPLES_KEY] = np.array(x, dtype=float)
    return out


def _session(profile, ticks: int, clock: str, rate_hz: float, spin_s: float = DEFAULT_SPIN_S,
             realtime: str = "auto", loop_cpu: int | None = None):
    from exoframe.runtime import RunOptions, build_session

    # wall time on both clocks: the back-to-back rounds' per-tick minimum removes the host's share (and a CPU
    # clock read costs a system call per stage timer here, which the tick's timing would then include)
    opts = RunOptions(duration_s=ticks / rate_hz, rate_hz=rate_hz, clock=clock, spin_s=spin_s, record=False,
                      realtime=realtime, compute_basis="wall", loop_cpu=loop_cpu)
    return build_session(profile, opts)


def bench_teleop(profile, ticks: int = 5000, rate_hz: float = 500.0) -> dict:
    """Back-to-back ticks with the sim clock, through the one tick loop: total (excluding the simulated
    world: slave physics and the simulated operator), per stage, and the world's own cost; µs."""
    s = _session(profile, ticks, "sim", rate_hz)
    names = MASTER_STAGES + SLAVE_STAGES
    per = np.zeros((ticks, len(names)))
    devsim = np.zeros(ticks)
    m, sl = s.master, s.slave
    last = {"stages": list(m.stage_ns) + list(sl.stage_ns), "dev": m.device.sim_ns}

    def probe(i: int, t: float) -> None:  # after the timed part of tick i: its per-stage time
        cur = m.stage_ns + sl.stage_ns
        per[i] = np.subtract(cur, last["stages"]) * 1e-3
        dev = m.device.sim_ns
        devsim[i] = (dev - last["dev"]) * 1e-3
        per[i, 0] -= devsim[i]  # master_read without the simulated operator
        last["stages"], last["dev"] = cur, dev

    # gc disabled: measure the code, not the collector's pauses (reported separately by the paced loop)
    s.loop.run(after_tick=probe, gc_mode="disable")
    # what the run computed: the same in every round of the same session (it is deterministic), so
    # the rounds are replays and each tick's minimum over them is its cost without interference
    replay = digest(m.state.q_rad, m.tau_cmd, sl.state.q_rad, sl.q_cmd, sl.state.wrench_n)
    total = s.loop.stats.compute_us[:ticks]
    skip = min(100, ticks // 10)  # warm-up
    stages = {n: _pct(per[skip:, k], keep=True) for k, n in enumerate(names) if n != "physics"}
    # the framework alone: also without the slave plugin's simulator API calls (pybullet command / read)
    sim_io = per[skip:, names.index("slave_command")] + per[skip:, names.index("slave_read")]
    framework = total[skip:] - sim_io
    return {"total": _pct(total[skip:], keep=True), "stages": stages,
            "physics": _pct(per[skip:, names.index("physics")], keep=True),
            "simulated_operator": _pct(devsim[skip:]), "framework_only": _pct(framework, keep=True),
            "ticks": ticks, "rate_hz": rate_hz, "faults": len(s.faults_master) + len(s.faults_slave),
            DIGEST_KEY: replay}


def bench_paced(profile, seconds: float = 60.0, rate_hz: float = 1000.0, spin_s: float = DEFAULT_SPIN_S,
                realtime: str = "auto", loop_cpu: int | None = None) -> dict:
    """The full teleop tick inside a :class:`RealClock` loop: lateness, compute and deadline misses, how many of
    those the loop's thread waiting for a CPU caused (:mod:`exoframe.bench.cpu_wait`), the first tick's compute
    (the slave's latch), and the machine's own floor (:mod:`exoframe.bench.host_baseline`): an empty loop on the
    same clock and scheduling for as long, just before, and the periods in which it alone started so late that
    a tick of this run's compute p50 would have missed.

    ``spin_s``: the clock's spin before each deadline, s (>= the period: a busy wait); ``realtime``: the loop
    thread's scheduling, as ``exoframe run --realtime``; ``loop_cpu``: the run's and the empty loop's CPU
    (``--loop-cpu``, :mod:`exoframe.runtime.placement`), None: not placed."""
    ticks = int(seconds * rate_hz)
    s = _session(profile, ticks, "real", rate_hz, spin_s, realtime, loop_cpu)
    # the machine's own floor, measured just before for as long, on the same clock, scheduling and CPU
    with on_loop_cpu(s.loop.placement):
        base = host_baseline(seconds, rate_hz, spin_s, realtime)
    probe = CpuWaitProbe(ticks)
    try:
        s.run(after_tick=probe.sample)
    finally:
        probe.close()
    ts = s.loop.stats.summary()
    k = max(1, s.ticks_done)
    causes = probe.split_misses(s.loop.stats, k)
    world = _pct(s.loop.world_us[:k])
    hb = summarise_baseline(base, ts["compute_us"]["p50"], ts["compute_us"]["p50"] + world["p50_us"])
    return {"seconds": seconds, "rate_hz": rate_hz, "spin_us": spin_s * 1e6, "busy_wait": s.clock.busy_wait,
            "ticks": s.ticks_done,
            "deadline_misses": ts["deadline_misses"], "clock_misses": getattr(s.clock, "misses", 0),
            # the periods that got no tick at all: the clock skips ahead after a stall of over a period
            "periods_skipped": max(0, s.clock.tick - s.ticks_done),
            "miss_fraction": ts["deadline_misses"] / k, "empty_loop_miss_fraction": hb["fraction"],
            "placement": s.loop.placement_info,
            "misses_from_cpu_wait": causes["misses_from_cpu_wait"], "cpu_wait_ms": causes["cpu_wait_ms"],
            "loop_policy": s.loop.scheduling["policy"], "duty_max": s.loop.scheduling.get("duty_max"),
            "lateness": {"p50_us": ts["lateness_us"]["p50"], "p99_us": ts["lateness_us"]["p99"],
                         "max_us": ts["lateness_us"]["max"]},
            "total": {"p50_us": ts["compute_us"]["p50"], "p99_us": ts["compute_us"]["p99"],
                      "max_us": ts["compute_us"]["max"]},
            "first_tick_us": float(s.loop.stats.compute_us[0]),
            "world_sim": world,
            "host_baseline": hb}


def bench_wait_only(seconds: float = 5.0, rate_hz: float = 1000.0, spin_s: float = 0.0005) -> dict:
    """An empty loop on RealClock (hybrid wait) vs plain ``time.sleep`` pacing: lateness p50/p99."""
    from exoframe.clock import RealClock

    n = int(seconds * rate_hz)
    c = RealClock(1.0 / rate_hz, spin_s=spin_s)
    c.start()
    hybrid = np.array([c.wait_next() for _ in range(n)]) * 1e6
    dt = 1.0 / rate_hz
    t0 = time.perf_counter()
    plain = np.zeros(n)
    for i in range(n):
        deadline = t0 + (i + 1) * dt
        rem = deadline - time.perf_counter()
        if rem > 0:
            time.sleep(rem)
        plain[i] = (time.perf_counter() - deadline) * 1e6
    return {"hybrid_sleep_spin": {"p50_us": float(np.median(hybrid)), "p99_us": float(np.percentile(hybrid, 99)),
                                  "misses": int(c.misses)},
            "plain_sleep": {"p50_us": float(np.median(plain)), "p99_us": float(np.percentile(plain, 99)),
                            "misses": int((plain > dt * 1e6).sum())}}
