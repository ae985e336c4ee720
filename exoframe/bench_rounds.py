"""Repeated benchmark rounds summarised as one result: the median of each percentile and its spread.

On a shared 2-core VM one run's p99 moves by 2x with the host's load: a timer interrupt or a stolen time
slice landing inside 1 % of the samples decides it. ``exoframe bench --repeat N`` therefore runs N rounds,
interleaved (tick, subsystems, tick, subsystems, ...) so that a noisy minute spreads over every
benchmark, and reports for every statistic the median over the rounds plus ``[min, max]``.
"""

from __future__ import annotations

import statistics

#: the statistics that are summarised across rounds (every other leaf is taken from the first round)
PERCENTILE_KEYS = ("p50_us", "p99_us", "max_us")


def combine_rounds(rounds: list[dict]) -> dict:
    """One result of the same shape as each round's, every ``p50_us`` / ``p99_us`` / ``max_us`` replaced by
    its median over ``rounds``, with a sibling ``spread`` = ``{key: [min, max]}`` and ``rounds`` = N.

    A key missing from some round (e.g. a subsystem that failed once) is summarised over the rounds that
    have it; ``rounds`` in that dict then says how many. Raises ``ValueError`` on an empty list.
    """
    if not rounds:
        raise ValueError("combine_rounds needs at least one round")
    return _combine(rounds)


def _combine(items: list) -> object:
    first = items[0]
    if not isinstance(first, dict):
        return first
    dicts = [d for d in items if isinstance(d, dict)]
    out: dict = {}
    spread: dict = {}
    for key in first:
        present = [d[key] for d in dicts if key in d]
        if key in PERCENTILE_KEYS and all(isinstance(v, (int, float)) for v in present):
            out[key] = float(statistics.median(present))
            spread[key] = [float(min(present)), float(max(present))]
        else:
            out[key] = _combine(present)
    if spread:
        out["spread"] = spread
        out["rounds"] = len(dicts)
    return out
