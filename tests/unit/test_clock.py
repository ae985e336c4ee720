import time

import numpy as np
import pytest

from exoframe.clock import RealClock, SimClock, make_clock
from exoframe.exceptions import ConfigError
from exoframe.runtime.loop import TickStats


def test_sim_clock_advances_exactly_dt_and_never_sleeps():
    c = SimClock(0.002)
    c.start()
    w0 = time.perf_counter()
    for _ in range(5000):
        assert c.wait_next() == 0.0
    assert time.perf_counter() - w0 < 0.5
    assert c.tick == 5000
    assert c.now() == pytest.approx(10.0, abs=1e-12)


def test_real_clock_paces_at_the_requested_rate():
    c = RealClock(0.002)
    c.start()
    w0 = time.perf_counter()
    lates = [c.wait_next() for _ in range(100)]
    elapsed = time.perf_counter() - w0
    # 100 ticks of 2 ms: never early; loose upper bound (noisy machines), real numbers come from `exoframe bench`
    assert elapsed >= 0.2 - 1e-4
    assert elapsed < 1.0  # 5x the 0.2 s idle figure: a stall on a loaded host skips ticks, never adds them
    assert min(lates) >= 0.0


def test_real_clock_skips_ahead_after_a_stall_instead_of_bursting():
    c = RealClock(0.001)
    c.start()
    c.wait_next()
    misses = c.misses  # the first wait may already be late on a busy machine: count the stall's own miss
    time.sleep(0.02)  # a 20-tick stall
    late = c.wait_next()
    assert c.misses == misses + 1  # one miss for the whole stall, not one per skipped tick
    assert late < 0.001
    assert c.tick >= 20


@pytest.mark.parametrize("kind, rate", [("sim", 0), ("sim", -5), ("bogus", 500), ("real", 1e9)])
def test_make_clock_rejects_bad_input(kind, rate):
    with pytest.raises(ValueError):
        make_clock(kind, rate)


def test_tick_stats_counts_misses_and_percentiles():
    s = TickStats(1000, 0.002)
    for i in range(1000):
        s.record(100.0 if i % 100 else 2500.0, 0.0)
    out = s.summary()
    assert out["deadline_misses"] == 10
    assert out["compute_us"]["p50"] == 100.0
    assert out["compute_us"]["max"] == 2500.0
    assert np.isclose(out["compute_us"]["p99"], np.percentile(s.compute_us, 99))


def test_a_busy_wait_clock_paces_without_ever_sleeping(monkeypatch):
    import exoframe.clock as clock_mod

    calls = []
    monkeypatch.setattr(clock_mod.time, "sleep", lambda s: calls.append(s))
    busy = RealClock(0.001, spin_s=0.001)
    assert busy.busy_wait
    busy.start()
    w0 = time.perf_counter()
    lates = [busy.wait_next() for _ in range(50)]
    assert time.perf_counter() - w0 >= 0.05 - 1e-4 and min(lates) >= 0.0  # still paced at 1 kHz
    assert calls == []
    hybrid = RealClock(0.001, spin_s=0.0002)  # sleeps until 0.2 ms before each deadline
    assert not hybrid.busy_wait
    hybrid.start()
    for _ in range(20):
        hybrid.wait_next()
    assert len(calls) >= 10 and max(calls) <= 0.001 - 0.0002 + 1e-9


@pytest.mark.parametrize("spin", [-1e-4, float("nan"), float("inf")])
def test_real_clock_rejects_a_bad_spin(spin):
    with pytest.raises(ValueError, match="spin_s must be finite and >= 0"):
        RealClock(0.001, spin_s=spin)
    with pytest.raises(ValueError, match="spin_s"):
        make_clock("real", 1000, spin)


def test_make_clock_passes_the_spin_to_the_real_clock():
    c = make_clock("real", 500, 0.002)
    assert isinstance(c, RealClock) and c.spin_s == 0.002 and c.busy_wait


def test_a_duty_cap_turns_spin_into_sleep_past_its_share_of_the_period(monkeypatch):
    """duty_max d: the thread is on the CPU at most d of each period, tick and spin together, so the clock
    sleeps (1 - d) dt of every period whatever the tick's work below d dt (closed form: sleep = remaining -
    spin with spin = d dt - (dt - remaining)). Even a busy wait then sleeps; a real thread's CPU time follows."""
    import exoframe.clock as clock_mod

    calls = []
    real_sleep = time.sleep
    monkeypatch.setattr(clock_mod.time, "sleep", lambda s: calls.append(s))
    busy = RealClock(0.001, spin_s=0.001, duty_max=0.6)
    busy.start()
    for k in range(40):
        t_end = time.perf_counter() + (0.0003 if k % 2 else 0.0)  # a tick of 0 or 0.3 ms of work
        while time.perf_counter() < t_end:
            pass
        busy.wait_next()
    # without the cap a busy wait never sleeps (0 calls); with it every period on time sleeps (40 on an idle
    # machine, 29 seen at load 6: a preempted period overruns and has nothing left to sleep), so a quarter is
    # the bound; a sleep is shorter only after a tick that overran d dt
    assert len(calls) >= 10 and max(calls) <= 0.0004 + 1e-9
    assert np.median(calls) == pytest.approx(0.0004, abs=1e-6)
    monkeypatch.setattr(clock_mod.time, "sleep", real_sleep)
    capped = RealClock(0.001, spin_s=0.001, duty_max=0.5)
    capped.start()
    c0, w0 = time.thread_time(), time.perf_counter()
    for _ in range(200):
        capped.wait_next()
    assert (time.thread_time() - c0) / (time.perf_counter() - w0) < 0.7  # a busy wait's would be about 1


@pytest.mark.parametrize("duty", [0.0, -0.5, 1.5, float("nan")])
def test_a_bad_duty_cap_is_refused_by_range(duty):
    with pytest.raises(ValueError, match=r"duty_max must be in \(0, 1\]"):
        RealClock(0.001, duty_max=duty)
    c = RealClock(0.001)
    with pytest.raises(ValueError, match="duty_max"):
        c.duty_max = duty
    assert c.duty_max is None


# --- how a tick's compute is measured (Clock.compute_basis) --------------------------------------------------

class _Station:
    """A stand-in station whose tick either waits off the CPU (sleeps) or works on it, for ``tick_s``."""

    def __init__(self, tick_s: float, on_cpu: bool) -> None:
        self.tick_s, self.on_cpu = tick_s, on_cpu

    def tick(self, t: float) -> None:
        if self.on_cpu:  # burn this thread's own CPU time (not wall time: a stolen slice would not count)
            end = time.thread_time() + self.tick_s
            while time.thread_time() < end:
                pass
        else:
            time.sleep(self.tick_s)

    def start(self, t: float) -> None:
        pass

    def shutdown(self) -> None:
        pass


def _misses(clock, station, n: int = 12) -> dict:
    from exoframe.runtime.loop import TickLoop

    loop = TickLoop((station,), clock, n)
    loop.run()
    return loop.timing_summary()


def test_the_sim_clock_charges_a_tick_its_cpu_time_not_its_waits():
    # a tick that waits 3 ms off the CPU (a simulator process's reply, a core taken by another process) fits
    # a 2 ms period on the CPU basis; the same tick on the wall basis misses every deadline
    cpu = _misses(SimClock(0.002), _Station(0.003, on_cpu=False))
    wall = _misses(SimClock(0.002, "wall"), _Station(0.003, on_cpu=False))
    assert cpu["tick_compute_basis"] == "cpu" and wall["tick_compute_basis"] == "wall"
    assert cpu["deadline_misses"] == 0
    assert cpu["tick_compute_us"]["p50"] < 1000.0  # the sleep call's own cost, not its 3000 us
    assert wall["deadline_misses"] == 12
    assert wall["tick_compute_us"]["p50"] >= 3000.0


def test_the_cpu_basis_still_counts_a_tick_whose_own_work_overruns():
    s = _misses(SimClock(0.002), _Station(0.003, on_cpu=True), n=5)
    assert s["deadline_misses"] == 5
    assert s["tick_compute_us"]["p50"] >= 2900.0


def test_compute_bases_are_validated_and_the_real_clock_keeps_wall_time():
    assert SimClock(0.002).compute_ns is time.thread_time_ns
    assert SimClock(0.002, "wall").compute_ns is time.perf_counter_ns
    assert RealClock(0.001).compute_basis == "wall" and RealClock(0.001).compute_ns is time.perf_counter_ns
    assert make_clock("sim", 500.0, compute_basis="wall").compute_basis == "wall"
    assert make_clock("sim", 500.0).compute_basis == "cpu"
    with pytest.raises(ConfigError, match=r"compute_basis 'gpu' unknown; allowed: wall, cpu"):
        SimClock(0.002, "gpu")
    with pytest.raises(ConfigError, match=r"real clock measures compute in wall time.*allowed here: wall"):
        make_clock("real", 1000.0, compute_basis="cpu")
