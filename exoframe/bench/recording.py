"""``exoframe bench`` entry ``recording``: the MCAP log's cost on the tick, recording on against off.

The same session (the profile's plugins, with an output directory so the trace streams) is run with the MCAP
sink off and on: back-to-back on the sim clock (tick compute p50 / p99; the writer process runs beside the
loop, so what it takes from the tick shows here) and paced at 1 kHz on the real clock (deadline misses,
lateness).
Numbers are reported, never asserted; the issue's goal is at most +10 % on the p50 and no added misses.
"""

from __future__ import annotations

import tempfile

from exoframe.clock import DEFAULT_SPIN_S


def _run(profile, ticks: int, clock: str, rate_hz: float, mcap: bool) -> dict:
    from exoframe.runtime import RunOptions, build_session

    with tempfile.TemporaryDirectory() as out:
        opts = RunOptions(duration_s=ticks / rate_hz, rate_hz=rate_hz, clock=clock, spin_s=DEFAULT_SPIN_S,
                          out_dir=out, mcap=mcap)
        s = build_session(profile, opts)
        s.run()
        summary = s.write_outputs(out)
    rec = summary.get("recording", {})
    return {"p50_us": summary["tick_compute_us"]["p50"], "p99_us": summary["tick_compute_us"]["p99"],
            "lateness_p99_us": summary["tick_lateness_us"]["p99"], "deadline_misses": summary["deadline_misses"],
            "ticks": summary["ticks"], "messages": rec.get("messages", 0),
            "dropped_blocks": rec.get("dropped_blocks", 0)}


def bench_recording(n: int = 5000, profile=None) -> dict:
    """Recording off vs on: ``n`` back-to-back sim-clock ticks at 500 Hz and ``n`` paced 1 kHz real-clock
    ticks each; top-level ``p50_us`` / ``p99_us`` are the recorded sim run's, ``p50_ratio`` on over off."""
    if profile is None:
        raise ValueError("the recording benchmark needs the operator's profile")
    n = max(100, int(n))
    sim_off = _run(profile, n, "sim", 500.0, False)
    sim_on = _run(profile, n, "sim", 500.0, True)
    paced_off = _run(profile, n, "real", 1000.0, False)
    paced_on = _run(profile, n, "real", 1000.0, True)
    return {"p50_us": sim_on["p50_us"], "p99_us": sim_on["p99_us"],
            "p50_ratio": sim_on["p50_us"] / sim_off["p50_us"] if sim_off["p50_us"] else None,
            "sim_500hz": {"off": sim_off, "on": sim_on}, "paced_1khz": {"off": paced_off, "on": paced_on}}
