"""``exoframe bench``'s real-time entries: side_costs (loop-thread CPU on/off per feature, the side processes'
own CPU) and paced_placement (misses beside the same run's empty loop, placed vs unplaced), on short runs.
Numbers are reported by the bench, never asserted here beyond what could not be otherwise."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from exoframe.bench.side_costs import children_cpu_s

DEMO = Path(__file__).resolve().parents[2] / "profiles" / "demo.toml"


def test_children_cpu_reads_a_busy_child():
    import subprocess
    import sys

    p = subprocess.Popen([sys.executable, "-c", "import time\nt=time.process_time()\nwhile time.process_time()-t<0.3:"
                          " pass\ntime.sleep(30)"])
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            got = children_cpu_s().get(p.pid)
            if got is not None and got[1] >= 0.29:
                break
            time.sleep(0.05)
        assert got is not None and 0.29 <= got[1] < 5.0, got
    finally:
        p.kill()
        p.wait()


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="placement needs two CPUs")
def test_side_costs_and_paced_placement_on_short_runs():
    pytest.importorskip("exoframe_pybullet")
    from exoframe.bench.paced_placement import bench_paced_placement
    from exoframe.bench.side_costs import bench_side_costs
    from exoframe.profile import load_profile

    profile = load_profile(DEMO)
    cpu = sorted(os.sched_getaffinity(0))[-1]
    rec = bench_side_costs(profile, ticks=100, rounds=1, features=("recording",), loop_cpu=cpu)["recording"]
    assert rec["loop_cpu_ratio"] == pytest.approx(rec["loop_cpu_us_on"] / rec["loop_cpu_us_off"])  # one round
    assert rec["round_ratios"] == [pytest.approx(rec["loop_cpu_ratio"])]
    assert rec["loop_cpu_us_off"] > 0 and rec["loop_cpu"] == cpu
    # one round: each tick's minimum over the rounds is that round's tick
    assert rec["loop_cpu_replay_min_us_on"] == pytest.approx(rec["loop_cpu_us_on"])
    writers = [p for p in rec["side_processes_on"] if "writer_process" in p["process"]]
    assert writers and writers[0]["cpu_us_per_tick"] >= 0  # the writer process, found among the children
    assert not any("writer_process" in p["process"] for p in rec["side_processes_off"])
    with pytest.raises(ValueError, match="unknown"):
        bench_side_costs(profile, features=("nope",))
    pp = bench_paced_placement(profile, 0.2, rounds=1, loop_cpu=cpu, view=False)
    assert pp["placed"]["rounds"][0]["loop_cpu"] == cpu and pp["unplaced"]["rounds"][0]["loop_cpu"] is None
    for arm in ("placed", "unplaced"):
        a = pp[arm]
        assert a["excess_miss_fraction"] == pytest.approx(a["miss_fraction"] - a["empty_loop_miss_fraction"])


def test_replay_min_takes_each_ticks_minimum_over_the_rounds():
    import numpy as np

    from exoframe.bench.side_costs import _replay_min_mean

    runs = [{"per_tick_us": np.array([10.0, 50.0, 12.0, 99.0])}, {"per_tick_us": np.array([30.0, 11.0, 13.0])},
            {"per_tick_us": np.array([])}]
    assert _replay_min_mean(runs) == pytest.approx((10.0 + 11.0 + 12.0) / 3)  # the shortest round's ticks
    assert _replay_min_mean([]) == 0.0
