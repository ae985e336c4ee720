"""The one tick loop: every run kind (in-process session, networked station, bench) ticks its stations here.

Each period the loop ticks its stations in order (master before slave: the sample the master sends is the
one the slave maps in the same period), times them, subtracts the simulated world's own time (the slave's
physics step, the simulated operator: stand-ins for the real robot and the real person, not framework
compute), records the tick's compute (in the clock's :attr:`~exoframe.clock.Clock.compute_basis`: wall time, or
the thread's CPU time on the sim clock) and start lateness in :class:`TickStats`, lets the observers see the
tick (trace, probe, decimated telemetry, progress), and waits on the injected clock for the next period.

Observers run after the timed part and never inside it; ``before_tick`` (fault injection, tests) runs
before it.
"""

from __future__ import annotations

import gc
import time
from typing import Callable

import numpy as np

#: per-tick timing kept for the percentiles: the last this many ticks (35 min at 500 Hz), so a long run's
#: memory stays bounded (the deadline-miss count covers the whole run)
TIMING_CAPACITY = 1 << 20


class TickStats:
    """Fixed-capacity ring of per-tick compute time (µs) and start lateness (µs); counts deadline misses.

    :meth:`record` is allocation-free; :meth:`summary` computes percentiles once at the end.
    """

    def __init__(self, capacity: int, dt_s: float) -> None:
        self.capacity = max(1, int(capacity))
        self.compute_us = np.zeros(self.capacity)
        self.late_us = np.zeros(self.capacity)
        self.n = 0
        self.deadline_us = dt_s * 1e6
        self.misses = 0

    def record(self, compute_us: float, late_us: float) -> None:
        """One tick's compute time and how late it started, µs; a miss when together they pass the period."""
        i = self.n % self.capacity
        self.compute_us[i] = compute_us
        self.late_us[i] = late_us
        self.n += 1
        if compute_us + late_us > self.deadline_us:
            self.misses += 1

    @staticmethod
    def percentiles(x: np.ndarray) -> dict:
        """``{"p50", "p99", "max"}`` of ``x`` (zeros when empty)."""
        if x.size == 0:
            return {"p50": 0.0, "p99": 0.0, "max": 0.0}
        p50, p99 = np.percentile(x, [50, 99])
        return {"p50": float(p50), "p99": float(p99), "max": float(x.max())}

    def summary(self) -> dict:
        """Compute and lateness percentiles (µs), deadline misses and ticks recorded."""
        k = min(self.n, self.capacity)
        return {"compute_us": self.percentiles(self.compute_us[:k]),
                "lateness_us": self.percentiles(self.late_us[:k]),
                "deadline_misses": int(self.misses), "ticks": int(self.n)}


def world_ns_of(master=None, slave=None) -> Callable[[], int]:
    """A callable giving the simulated world's accumulated time, ns: the slave's physics step plus the
    simulated operator of the master device (``MasterDevice.sim_ns``), for the stations present."""
    if master is not None and slave is not None:
        st, dev = slave.stage_ns, master.device
        return lambda: st[3] + dev.sim_ns
    if slave is not None:
        st = slave.stage_ns
        return lambda: st[3]
    if master is not None:
        dev = master.device
        return lambda: dev.sim_ns
    return lambda: 0


class TickLoop:
    """Ticks ``stations`` every period of ``clock`` for ``n_ticks`` periods (or until :meth:`request_stop`).

    Args:
        stations: the stations, in tick order (each has ``start(t)``, ``tick(t)``, ``shutdown()``).
        clock: the injected :class:`~exoframe.clock.Clock`.
        n_ticks: periods to run.
        world_ns: accumulated simulated-world time, ns (:func:`world_ns_of`); excluded from compute.
        engage: the master station to engage once started (None: nothing engages here).
        trace: a :class:`~exoframe.runtime.trace.TraceWriter` recorded after each tick, or None.
        final_tick_on_stop: on a stop request run one more tick before leaving (a networked station: it
            carries the e-stop flag across the link), else leave at once.
        source: the master device, whose ``finished`` (:attr:`~exoframe.kinds.master.MasterDevice.finished`)
            ends the run after the tick that set it, or None.
        realtime: the :class:`~exoframe.runtime.realtime.RealtimeScheduling` the loop's thread takes for a
            paced clock's run (None: the thread's scheduling is left alone); its ``info`` says what it got.
        placement: the run's :class:`~exoframe.runtime.placement.CpuPlacement` (loop CPU, mlock, the collector
            frozen and disabled), entered at the loop's start and left on every exit path, or None.
    """

    def __init__(self, stations, clock, n_ticks: int, world_ns: Callable[[], int] | None = None, engage=None,
                 trace=None, final_tick_on_stop: bool = False, source=None, realtime=None, placement=None) -> None:
        self.stations = tuple(stations)
        self.clock = clock
        self.n_ticks = int(n_ticks)
        self.world_ns = world_ns or (lambda: 0)
        self.engage = engage
        self.trace = trace
        self.final_tick_on_stop = final_tick_on_stop
        self.source = source
        self.realtime = realtime
        self.placement = placement
        cap = max(1, min(self.n_ticks, TIMING_CAPACITY))
        self.stats = TickStats(cap, clock.dt_s)
        #: per-tick simulated-world time, µs (a ring of the last :data:`TIMING_CAPACITY` ticks)
        self.world_us = np.zeros(cap)
        self.ticks_done = 0
        self.wall_s = 0.0
        self.stop_requested = False
        self.stop_reason = ""

    def request_stop(self, reason: str) -> None:
        """Leave after the current tick (Ctrl-C, a signal, an observer)."""
        self.stop_requested = True
        self.stop_reason = reason

    def start(self) -> float:
        """Start the clock and the stations (and engage); returns the first tick's time, s."""
        self.clock.start()
        t = self.clock.now()
        for st in self.stations:
            st.start(t)
        from exoframe.runtime.signals import checkpoint

        checkpoint("loop:started")  # motors enabled, no tick yet
        if self.engage is not None:
            self.engage.engage()
        return t

    def run(self, before_tick=None, after_tick=None, progress=None, telemetry=None, telemetry_every: int = 100,
            gc_mode: str = "freeze", started: bool = False) -> None:
        """Run the loop; the stations are shut down on every exit path.

        Args:
            before_tick: ``before_tick(i, t)`` before tick ``i`` (fault injection, tests).
            after_tick: ``after_tick(i, t)`` after tick ``i`` was timed and traced (bench probes).
            progress: ``progress(done, n)``, about 20 times a run.
            telemetry: ``telemetry(t, i)`` every ``telemetry_every`` ticks (decimated observers).
            telemetry_every: the telemetry decimation, ticks (at least 1).
            gc_mode: ``"freeze"``: what was built before the loop moves to the permanent generation, so the
                collector's passes scan only what the loop allocates; ``"disable"``: no collection during
                the loop (the bench measures the code, not the collector).
            started: the caller already called :meth:`start`.
        """
        clock, stats, world_ns, world_us = self.clock, self.stats, self.world_ns, self.world_us
        ticks = tuple(st.tick for st in self.stations)
        trace = self.trace
        source = self.source
        ns = clock.compute_ns  # wall time, or the thread's CPU time on the sim clock (Clock.compute_basis)
        n = self.n_ticks
        wcap = world_us.shape[0]
        every = max(1, n // 20)
        decim = max(1, int(telemetry_every))
        wall0 = time.perf_counter()
        placement = self.placement
        own_gc = placement is None or not placement.gc_freeze  # else the placement freezes and disables it
        if own_gc:
            gc.collect()
            if gc_mode == "freeze":
                gc.freeze()
            else:
                gc.disable()
        rt = self.realtime if clock.paced else None
        # stopped before the first tick (Ctrl-C in a peer wait): only the stop tick runs, so no real-time set-up
        # (mlockall alone took 0.3-1 s on a loaded machine); the placement is still left below
        if self.stop_requested:
            rt = None
        try:
            if rt is not None:
                rt.enter(clock)  # before anything starts: a refused ``require`` leaves every motor off
            if placement is not None and not self.stop_requested:
                placement.enter_loop(clock.paced)  # the loop CPU, mlockall, the collector frozen
            t = clock.now() if started else self.start()
            late = 0.0
            for i in range(n):
                if self.stop_requested:
                    if self.final_tick_on_stop:
                        for tick in ticks:
                            tick(t)
                    break
                if before_tick is not None:
                    before_tick(i, t)
                w0 = world_ns()
                c0 = ns()
                for tick in ticks:
                    tick(t)
                c1 = ns()
                w = world_ns() - w0
                world_us[i % wcap] = w * 1e-3
                cu, lu = (c1 - c0 - w) * 1e-3, late * 1e6
                stats.record(cu, lu)
                if trace is not None:
                    trace.record(t, cu, lu)
                if after_tick is not None:
                    after_tick(i, t)
                if telemetry is not None and i % decim == 0:
                    telemetry(t, i)
                self.ticks_done = i + 1
                if progress is not None and (i % every == 0 or i == n - 1):
                    progress(i + 1, n)
                if source is not None and source.finished:  # a replayed recording ran out: a normal end
                    break
                late = clock.wait_next()
                t = clock.now()
        finally:
            if rt is not None:
                rt.exit()
            if placement is not None:
                placement.exit()
            if own_gc:
                if gc_mode == "freeze":
                    gc.unfreeze()
                else:
                    gc.enable()
            self.wall_s = time.perf_counter() - wall0
            for st in self.stations:
                st.shutdown()

    @property
    def scheduling(self) -> dict:
        """The loop thread's scheduling in this run (:attr:`RealtimeScheduling.info
        <exoframe.runtime.realtime.RealtimeScheduling.info>`, or why it was left alone)."""
        if self.realtime is not None and self.clock.paced:
            return dict(self.realtime.info)
        return {"policy": "normal", "priority": 0, "mode": None,
                "why": "not paced (sim clock)" if not self.clock.paced else "not asked"}

    def timing_summary(self) -> dict:
        """Deadline misses, compute and lateness percentiles (µs), the simulated world's own time, and the loop
        thread's scheduling (:mod:`exoframe.runtime.realtime`)."""
        ts = self.stats.summary()
        k = max(1, min(self.ticks_done, self.world_us.shape[0]))
        return {"deadline_misses": ts["deadline_misses"], "tick_compute_us": ts["compute_us"],
                "tick_compute_basis": self.clock.compute_basis,
                "tick_lateness_us": ts["lateness_us"], "world_sim_us": TickStats.percentiles(self.world_us[:k]),
                "scheduling": self.scheduling,
                "placement": self.placement_info}

    @property
    def placement_info(self) -> dict:
        """The run's CPU placement (:attr:`CpuPlacement.info <exoframe.runtime.placement.CpuPlacement.info>`):
        ``loop_cpu``, ``side_cpus``, ``mlock``, ``gc_frozen`` and why any was not had."""
        if self.placement is None:
            return {"loop_cpu": None, "side_cpus": None, "mlock": False, "gc_frozen": False, "why": "not asked"}
        return dict(self.placement.info)
