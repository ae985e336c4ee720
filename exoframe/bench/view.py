"""``exoframe bench`` entry ``view``: the paced 1 kHz teleop loop with the live view drawing beside it vs
without it (tick compute p50 / p99, deadline misses).

The view runs as in ``exoframe run --view``: its own thread reading the stations at its drawing rate and
updating the viser scene (the server keeps and serialises every update whether or not a browser is
connected; a connected browser adds only the socket sends). Off and on alternate over ``rounds`` so slow
drift of a shared machine falls on both.
"""

from __future__ import annotations

import numpy as np

from exoframe.clock import DEFAULT_SPIN_S


def _paced(profile, ticks: int, with_view: bool) -> dict:
    from exoframe.runtime import RunOptions, build_session

    s = build_session(profile, RunOptions(duration_s=ticks / 1000.0, rate_hz=1000.0, clock="real",
                                          spin_s=DEFAULT_SPIN_S, record=False))
    view = None
    if with_view:
        from exoframe.view.live import LiveView

        view = LiveView(s, lambda: s.estop.trigger("view", s.clock.now()), port=0).start()
    try:
        s.run()
    finally:
        frames = view.frames_drawn if view is not None else 0
        if view is not None:
            view.stop()
    ts = s.loop.stats.summary()
    return {"p50_us": ts["compute_us"]["p50"], "p99_us": ts["compute_us"]["p99"],
            "deadline_misses": ts["deadline_misses"], "ticks": s.ticks_done, "view_frames": frames}


def bench_view(n: int = 3000, profile=None, rounds: int = 2) -> dict:
    """``n`` paced 1 kHz ticks per arm and round, view off and on; medians over the rounds, µs."""
    if profile is None:
        from pathlib import Path

        from exoframe.profile import load_profile

        profile = load_profile(Path(__file__).resolve().parents[2] / "profiles" / "demo.toml")
    runs = {"off": [], "on": []}
    for _ in range(max(1, rounds)):
        for arm in ("off", "on"):
            runs[arm].append(_paced(profile, max(100, int(n)), arm == "on"))
    out = {}
    for arm, rs in runs.items():
        out[arm] = {"tick_p50_us": float(np.median([r["p50_us"] for r in rs])),
                    "tick_p99_us": float(np.median([r["p99_us"] for r in rs])),
                    "deadline_misses": int(sum(r["deadline_misses"] for r in rs)),
                    "ticks": int(sum(r["ticks"] for r in rs)), "view_frames": int(sum(r["view_frames"] for r in rs))}
    out["p50_increase_fraction"] = out["on"]["tick_p50_us"] / out["off"]["tick_p50_us"] - 1.0
    return out
