"""``exoframe bench`` entry ``recording``: what the streamed trace and the MCAP log cost the tick.

The same session (the profile's plugins) is run in three ways, interleaved over :data:`ROUNDS` rounds so that a
noisy minute of a shared machine spreads over all three:

* ``no_output``: no output directory (the trace kept in memory, no writer process): the baseline;
* ``csv``: an output directory with ``--no-record``: the writer process writes ``trace.csv`` only;
* ``mcap``: an output directory with the MCAP log: the same writer process writes ``trace.csv`` and ``run.mcap``.

Each is run back-to-back on the sim clock at 500 Hz (tick compute p50 / p99; the writer process runs beside
the loop, so what it takes from the tick shows here) and paced at 1 kHz on the real clock (deadline misses,
lateness). Per way: the rounds' values, their medians, and the misses summed over the rounds. ``handover``: the
loop's own cost of handing a full block to the writer process (the tick that fills it; no text is formatted).
Numbers are reported, never asserted; the goals (issue 19): recording on adds at most 10 % to the p50 and no
deadline misses, and an output directory alone about the baseline's misses.
"""

from __future__ import annotations

import statistics
import tempfile

from exoframe.clock import DEFAULT_SPIN_S

#: rounds of the three ways, interleaved
ROUNDS = 3
#: blocks timed for the loop's hand-over cost
HANDOVER_BLOCKS = 300
#: the three ways: (label, with an output directory, with the MCAP log)
WAYS = (("no_output", False, False), ("csv", True, False), ("mcap", True, True))


def _run(profile, ticks: int, clock: str, rate_hz: float, out_dir: bool, mcap: bool) -> dict:
    from exoframe.runtime import RunOptions, build_session

    with tempfile.TemporaryDirectory() as tmp:
        opts = RunOptions(duration_s=ticks / rate_hz, rate_hz=rate_hz, clock=clock, spin_s=DEFAULT_SPIN_S,
                          out_dir=tmp if out_dir else None, mcap=mcap, compute_basis="wall")
        s = build_session(profile, opts)
        s.run()
        if out_dir:
            s.trace.close()  # the writer process finishes trace.csv and run.mcap (plots are not measured)
        summary = s.summary()
        writer = s.trace.writer if s.trace is not None else None
    return {"p50_us": summary["tick_compute_us"]["p50"], "p99_us": summary["tick_compute_us"]["p99"],
            "lateness_p99_us": summary["tick_lateness_us"]["p99"], "deadline_misses": summary["deadline_misses"],
            "ticks": summary["ticks"], "messages": writer.messages if writer is not None else 0,
            "dropped_blocks": writer.dropped_blocks if writer is not None else 0,
            "csv_rows": writer.csv_rows if writer is not None else None}


def _handover(profile, mcap: bool, blocks: int = HANDOVER_BLOCKS) -> dict:
    """The loop's own cost of handing a block over: :meth:`TraceWriter.record` on the tick that fills the block
    (row copy, spill write, ring copy, frame), µs, ``blocks`` times; one record per 1 ms (a 1 kHz loop's
    period, slept: the writer process runs meanwhile)."""
    import time

    from exoframe.runtime import RunOptions, build_session

    with tempfile.TemporaryDirectory() as tmp:
        s = build_session(profile, RunOptions(duration_s=1.0, rate_hz=1000.0, out_dir=tmp, mcap=mcap))
        tr = s.trace
        k, t, us = tr.buffer.shape[0], 0.0, []
        for _ in range(blocks):
            for _ in range(k - 1):
                tr.record(t)
                t += 1e-3
                time.sleep(1e-3)
            t0 = time.perf_counter_ns()
            tr.record(t)
            us.append((time.perf_counter_ns() - t0) * 1e-3)
            t += 1e-3
            time.sleep(1e-3)
        tr.close()
    us.sort()
    return {"p50_us": statistics.median(us), "p99_us": us[int(0.99 * (len(us) - 1))], "blocks": blocks,
            "block_rows": k, "columns": len(tr.columns)}


def _combine(runs: list[dict]) -> dict:
    """The rounds of one way: medians of the timings, sums of the counts, and each round's values."""
    med = {k: statistics.median(r[k] for r in runs) for k in ("p50_us", "p99_us", "lateness_p99_us")}
    return {**med, "deadline_misses": sum(r["deadline_misses"] for r in runs),
            "ticks": sum(r["ticks"] for r in runs), "dropped_blocks": sum(r["dropped_blocks"] for r in runs),
            "rounds": runs}


def bench_recording(n: int = 5000, profile=None, rounds: int = ROUNDS, handover_blocks: int = HANDOVER_BLOCKS) -> dict:
    """The three ways (:data:`WAYS`) over ``rounds`` interleaved rounds: ``n`` back-to-back sim-clock ticks at
    500 Hz and ``n`` paced 1 kHz real-clock ticks each. Top-level ``p50_us`` / ``p99_us`` are the recorded sim
    run's medians, ``p50_ratio`` its p50 over the baseline's; ``paced_misses`` the misses per way; ``handover``
    the loop's cost of handing over a block (``handover_blocks`` timed)."""
    if profile is None:
        raise ValueError("the recording benchmark needs the operator's profile")
    if not 1 <= int(rounds) <= 20:
        raise ValueError(f"rounds {rounds}: allowed 1..20")
    n = max(100, int(n))
    sim = {label: [] for label, _, _ in WAYS}
    paced = {label: [] for label, _, _ in WAYS}
    for _ in range(int(rounds)):
        for label, out_dir, mcap in WAYS:
            sim[label].append(_run(profile, n, "sim", 500.0, out_dir, mcap))
        for label, out_dir, mcap in WAYS:
            paced[label].append(_run(profile, n, "real", 1000.0, out_dir, mcap))
    sim_c = {k: _combine(v) for k, v in sim.items()}
    paced_c = {k: _combine(v) for k, v in paced.items()}
    base = sim_c["no_output"]["p50_us"]
    return {"p50_us": sim_c["mcap"]["p50_us"], "p99_us": sim_c["mcap"]["p99_us"],
            "p50_ratio": sim_c["mcap"]["p50_us"] / base if base else None, "rounds": int(rounds),
            "paced_misses": {k: f"{v['deadline_misses']} of {v['ticks']}" for k, v in paced_c.items()},
            "sim_500hz": sim_c, "paced_1khz": paced_c,
            "handover": {"csv": _handover(profile, False, handover_blocks),
                         "mcap": _handover(profile, True, handover_blocks)}}
