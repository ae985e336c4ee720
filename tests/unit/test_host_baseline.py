"""The machine's floor under a paced loop's misses (exoframe.bench.host_baseline): an empty loop's lateness."""

import time

import numpy as np

from exoframe.bench.host_baseline import host_baseline, periods_lost, summarise


def test_periods_lost_follows_the_loops_rule():
    """A tick misses when lateness + compute exceed the period; worked by hand for a 250 µs tick at 1 kHz."""
    late = np.array([0.0, 749.0, 751.0, 2000.0, 10.0])
    assert periods_lost(late, 250.0, 1000.0) == 2  # 751 + 250 and 2000 + 250 exceed 1000; 749 + 250 does not
    assert periods_lost(late, 0.0, 1000.0) == 1
    assert periods_lost(late, 995.0, 1000.0) == 4


def test_a_stall_shows_as_the_next_ticks_full_lateness():
    """A body that stalls 3.5 ms every 50th tick: the tick after each stall starts at least 2.5 ms late against its
    own deadline (the clock then skips periods and reports only the remainder, which would hide it), so the
    floor for even a zero-cost tick counts every stall; the other ticks stay within a period."""
    stalls = []

    def body(i):
        if i % 50 == 10:
            stalls.append(i)
            time.sleep(3.5e-3)

    b = host_baseline(0.4, 1000.0, realtime="off", body=body)
    late = b["late_us"]
    after = np.array(stalls[:-1]) + 1 if stalls[-1] + 1 >= b["ticks"] else np.array(stalls) + 1
    assert b["ticks"] == 400 and len(stalls) == 8
    assert (late[after] > 2500.0).all()
    assert periods_lost(late, 0.0, 1000.0) >= len(after)
    s = summarise(b, 0.0)
    assert s["periods_lost"] >= len(after) and "late_us" not in s and s["lateness_us"]["max"] > 2500.0


def test_the_paced_bench_reports_the_floor_beside_its_misses():
    """bench_paced runs the empty loop for as long as its own run, on the same scheduling, and states the floor
    for its own compute p50; the first tick's compute (the slave's latch) is reported apart."""
    from pathlib import Path

    import pytest

    pytest.importorskip("exoframe_pybullet")
    from exoframe.bench.teleop import bench_paced
    from exoframe.profile import load_profile

    prof = load_profile(Path(__file__).resolve().parents[2] / "profiles" / "demo.toml")
    r = bench_paced(prof, seconds=0.3, realtime="off")
    hb = r["host_baseline"]
    assert hb["ticks"] == 300 == r["ticks"] and hb["loop_policy"] == r["loop_policy"]
    assert hb["compute_us"] == r["total"]["p50_us"] and 0 <= hb["periods_lost"] <= hb["ticks"]
    assert r["first_tick_us"] > 0.0 and r["periods_skipped"] >= 0


def test_a_tick_that_fills_the_period_carries_a_stall_into_the_next_ticks():
    """Worked by hand, 1 kHz: one 900 µs late start. A 200 µs tick of 800 µs wall misses once (the next two
    start 700 and 500 µs late and fit); a 400 µs tick of 800 µs wall misses twice (700 + 400 > 1000); without
    the carry each tick is alone and it is one miss either way. A 2500 µs stall: the clock skips two periods
    and the tick starts 500 µs late."""
    late = np.array([0.0, 900.0, 0.0, 0.0, 0.0])
    assert periods_lost(late, 200.0, 1000.0, wall_us=800.0) == 1
    assert periods_lost(late, 400.0, 1000.0, wall_us=800.0) == 2
    assert periods_lost(late, 400.0, 1000.0) == 1
    assert periods_lost(np.array([2500.0]), 400.0, 1000.0, wall_us=400.0) == 0
    assert periods_lost(np.array([2500.0]), 600.0, 1000.0, wall_us=600.0) == 1
