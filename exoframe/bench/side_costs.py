"""``exoframe bench`` entry ``side_costs``: what each side feature costs the loop's thread, in its own CPU time,
as a ratio of the same run's feature-off arm (interleaved rounds), and what each side process costs per tick.

The host's noise moves wall-clock figures by 2x from one minute to the next; a ratio of two arms run in
alternation, each measured in the loop thread's CPU time (``time.thread_time_ns``: the time the thread was on
a CPU, not the time it waited for one), does not move with it. Per tick the loop thread's CPU time is read just
before the tick and just after the tick's observers (the trace's record, the view's publication), so the clock's
wait is not counted and everything the feature adds to the thread is.

Features (off -> on), each on the real clock at :data:`RATE_HZ` (:data:`FEATURE_RATE_HZ`) with the run's
placement (``loop_cpu``):

* ``recording``: no output directory -> ``trace.csv`` + ``run.mcap`` streamed by the writer process;
* ``view``: no view -> the live view's process drawing beside the run (``exoframe run --view``);
* ``mujoco``: the pybullet slave -> the MuJoCo slave (its physics is on the loop thread: counted);
* ``impedance``: pybullet in position mode -> pybullet in its torque-level Cartesian impedance mode;
* ``aimech``: the simulated exoskeleton -> the AIMech CAN driver against its motor simulator's process
  (``profiles/aimech-sim.toml``'s master).

Per arm: ``loop_cpu_us`` (mean and p50 per tick), and ``side_processes``: each child process's CPU time per
tick (µs, from ``/proc/<pid>/stat`` between the second and the last tick) and its share of one core.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

FEATURES = ("recording", "view", "mujoco", "impedance", "aimech")
RATE_HZ = 1000.0
#: a feature's own rate where 1 kHz cannot be had: the AIMech buses carry 14 frames a tick, over 1 Mbit/s's
#: bit-stuffed capacity at 1 kHz (the driver refuses it), so its two arms run at 500 Hz
FEATURE_RATE_HZ = {"aimech": 500.0}
ROOT = Path(__file__).resolve().parents[2]
_CLK_TCK = os.sysconf("SC_CLK_TCK")


def children_cpu_s(pid: int | None = None) -> dict[int, tuple[str, float]]:
    """``{pid: (command, user + system CPU time, s)}`` of every child process of ``pid`` (default: this one)."""
    pid = os.getpid() if pid is None else pid
    out = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            stat = Path(f"/proc/{d}/stat").read_text()
            fields = stat.rsplit(")", 1)[1].split()
            if int(fields[1]) != pid:
                continue
            cmd = Path(f"/proc/{d}/cmdline").read_bytes().split(b"\0")
        except (OSError, IndexError, ValueError):
            continue
        name = next((c.decode() for c in cmd[1:] if c and not c.startswith(b"-")), cmd[0].decode())
        if name == "-m" or name.endswith("python"):
            name = " ".join(c.decode() for c in cmd[1:3])
        out[int(d)] = (name.replace("-m ", ""), (int(fields[11]) + int(fields[12])) / _CLK_TCK)
    return out


def _options(feature: str, on: bool, profile, ticks: int, loop_cpu, out_dir):
    """(profile, RunOptions) of one arm."""
    from exoframe.runtime import RunOptions

    rate = FEATURE_RATE_HZ.get(feature, RATE_HZ)
    kw = dict(duration_s=ticks / rate, rate_hz=rate, clock="real", record=False, loop_cpu=loop_cpu)
    if feature == "recording" and on:
        kw.update(record=True, out_dir=out_dir, mcap=True)
    elif feature == "mujoco" and on:
        kw.update(slave="mujoco", slave_config={"robot": "panda"})
    elif feature == "impedance":
        kw.update(slave="pybullet", slave_config={"robot": "panda", "control_mode": "impedance" if on else "position"})
    elif feature == "aimech":
        from exoframe.profile import load_profile

        profile = load_profile(ROOT / "profiles" / "aimech-sim.toml")
        if not on:
            kw.update(master="sim-exo", master_config={})
    return profile, RunOptions(**kw)


def run_arm(feature: str, on: bool, profile, ticks: int, loop_cpu=None) -> dict:
    """One arm: the loop thread's CPU per tick and each side process's, µs."""
    from exoframe.runtime import build_session

    with tempfile.TemporaryDirectory() as tmp:
        prof, opts = _options(feature, on, profile, ticks, loop_cpu, tmp)
        s = build_session(prof, opts)
        view = None
        if feature == "view" and on:
            from exoframe.view.live import LiveView

            view = LiveView(s, lambda: None, port=0).start()
        cpu = np.zeros(max(1, ticks))
        marks: dict = {}
        tns = time.thread_time_ns
        c0 = [0]

        def before(_s, i, _t):
            if i == 1:
                marks["first"] = (time.perf_counter(), children_cpu_s())
            c0[0] = tns()

        publish = view.after_tick if view is not None else None

        def after(i, t):
            if publish is not None:
                publish(i, t)
            cpu[i] = tns() - c0[0]
            if i == ticks - 1:
                marks["last"] = (time.perf_counter(), children_cpu_s())

        try:
            s.run(before_tick=before, after_tick=after)
        finally:
            if view is not None:
                view.stop()
            if s.trace is not None:
                s.trace.close()
        k = max(1, s.ticks_done)
        per = cpu[1:k] * 1e-3
        side = []
        if "first" in marks and "last" in marks:
            (w0, a), (w1, b) = marks["first"], marks["last"]
            n = max(1, k - 2)
            for pid, (name, c1) in b.items():
                ca = a.get(pid, (name, 0.0))[1]
                side.append({"process": name, "pid": pid, "cpu_us_per_tick": (c1 - ca) * 1e6 / n,
                             "core_share": (c1 - ca) / max(1e-9, w1 - w0)})
        return {"loop_cpu_us": {"mean": float(per.mean()) if per.size else 0.0,
                                "p50": float(np.median(per)) if per.size else 0.0},
                "per_tick_us": per,
                "ticks": s.ticks_done, "deadline_misses": s.loop.stats.misses, "side_processes": side,
                "placement": s.loop.placement_info.get("loop_cpu"), "loop_policy": s.loop.scheduling["policy"]}


def bench_side_costs(profile, ticks: int = 3000, rounds: int = 2, features=FEATURES, loop_cpu=None) -> dict:
    """Each feature off and on over ``rounds`` rounds, the order alternating (off-on, on-off, ...: a drift of the
    machine or an order effect falls on both arms), ``ticks`` paced ticks per arm. Per feature:
    ``loop_cpu_ratio``, the median over the rounds of each round's on / off ratio of the mean loop-thread CPU
    per tick (``round_ratios``: each round's), the p50's the same way, the absolute figures beside them (the
    medians over the rounds, µs) and the side processes of each arm."""
    bad = sorted(set(features) - set(FEATURES))
    if bad:
        raise ValueError(f"side-cost features {bad} unknown; allowed: {', '.join(FEATURES)}")
    if not 1 <= int(rounds) <= 20:
        raise ValueError(f"rounds {rounds}: allowed 1..20")
    ticks = max(50, int(ticks))
    out: dict = {}
    for feature in features:
        arms: dict = {"off": [], "on": []}
        try:
            for r in range(int(rounds)):
                for arm in (("off", "on") if r % 2 == 0 else ("on", "off")):
                    arms[arm].append(run_arm(feature, arm == "on", profile, ticks, loop_cpu))
        except Exception as err:  # a plugin not installed here: said, the other features still measured
            out[feature] = {"error": f"{type(err).__name__}: {err}"}
            continue
        med = {arm: statistics.median(r["loop_cpu_us"]["mean"] for r in rs) for arm, rs in arms.items()}
        p50 = {arm: statistics.median(r["loop_cpu_us"]["p50"] for r in rs) for arm, rs in arms.items()}
        ratios = [a["loop_cpu_us"]["mean"] / b["loop_cpu_us"]["mean"] for a, b in zip(arms["on"], arms["off"])
                  if b["loop_cpu_us"]["mean"] > 0]
        p50_ratios = [a["loop_cpu_us"]["p50"] / b["loop_cpu_us"]["p50"] for a, b in zip(arms["on"], arms["off"])
                      if b["loop_cpu_us"]["p50"] > 0]
        rmin = {arm: _replay_min_mean(rs) for arm, rs in arms.items()}
        out[feature] = {"loop_cpu_ratio": statistics.median(ratios) if ratios else None,
                        "loop_cpu_replay_min_ratio": (rmin["on"] / rmin["off"]) if rmin["off"] else None,
                        "loop_cpu_replay_min_us_off": rmin["off"], "loop_cpu_replay_min_us_on": rmin["on"],
                        "loop_cpu_p50_ratio": statistics.median(p50_ratios) if p50_ratios else None,
                        "round_ratios": ratios,
                        "loop_cpu_us_off": med["off"], "loop_cpu_us_on": med["on"],
                        "loop_cpu_p50_us_off": p50["off"], "loop_cpu_p50_us_on": p50["on"],
                        "rounds": int(rounds), "ticks": ticks, "rate_hz": FEATURE_RATE_HZ.get(feature, RATE_HZ),
                        "loop_cpu": loop_cpu,
                        "side_processes_on": _side_summary(arms["on"]),
                        "side_processes_off": _side_summary(arms["off"]),
                        "deadline_misses": {arm: [r["deadline_misses"] for r in rs] for arm, rs in arms.items()}}
    return out


def _replay_min_mean(runs: list[dict]) -> float:
    """The mean over ticks of each tick's minimum loop-thread CPU over the arm's rounds, µs: every round replays
    the same ticks (the same path, the same physics), so the minimum is the tick's cost with the host's
    interference (another process's cache misses, a preemption inside the tick) taken out."""
    per = [r["per_tick_us"] for r in runs if r["per_tick_us"].size]
    if not per:
        return 0.0
    n = min(p.size for p in per)
    return float(np.min(np.stack([p[:n] for p in per]), axis=0).mean())


def _side_summary(runs: list[dict]) -> list[dict]:
    """Per process name: the medians over the rounds of its CPU per tick and core share."""
    by: dict = {}
    for r in runs:
        for p in r["side_processes"]:
            by.setdefault(p["process"], []).append(p)
    return [{"process": name, "cpu_us_per_tick": statistics.median(p["cpu_us_per_tick"] for p in ps),
             "core_share": statistics.median(p["core_share"] for p in ps)} for name, ps in sorted(by.items())]
