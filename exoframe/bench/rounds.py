"""Repeated benchmark rounds summarised as one result: the median of each statistic and its spread.

On a shared 2-core VM one run's p99 moves by 2x with the host's load: a timer interrupt or a stolen time
slice landing inside 1 % of the samples decides it. ``exoframe bench --repeat N`` therefore runs N rounds,
interleaved (tick, subsystems, tick, subsystems, ...) so that a noisy minute spreads over every
benchmark, and combines them with :func:`combine_rounds`.
"""

from __future__ import annotations

import statistics

from exoframe.bench.replay import DIGEST_KEY, SAMPLES_KEY, replay_minimum, strip_samples

#: percentiles: the median over the rounds, with ``spread`` = [min, max]
PERCENTILE_KEYS = ("p50_us", "p99_us")
#: keys that mark a round's entry as failed (a subsystem that raised or is not installed)
FAILURE_KEYS = ("error", "unavailable")


def combine_rounds(rounds: list[dict]) -> dict:
    """Combine benchmark results of the same shape into one.

    * ``p50_us`` / ``p99_us``: the median over the rounds that measured them, with a sibling
      ``spread = {key: [min, max]}`` and ``rounds`` = how many rounds measured them;
    * ``max_us``: the largest over the rounds (the worst case stays the worst case);
    * other numbers (counts, ratios): the median; booleans (``meets_target``): True only if true in every
      round; anything else (strings): the first round's;
    * an entry that failed in some rounds (``{"error": ...}``) is combined over the rounds where it worked
      and gets ``failed_rounds`` and the first ``error`` message; one that failed in every round stays as the
      first failure. ``None`` values (nothing measured) are left out of the statistics;
    * an entry whose rounds kept their per-sample times (``samples_us``, see :mod:`exoframe.bench.replay`)
      gets ``replay_min``: the percentiles of each sample's minimum over the rounds, when the rounds'
      ``replay_digest`` (at that level or above) shows they computed the same thing; an entry under a
      digest gets ``identical_replays``.

    A single round is returned as it was measured, without its per-sample arrays. Raises ``ValueError`` on
    an empty list.
    """
    if not rounds:
        raise ValueError("combine_rounds needs at least one round")
    if len(rounds) == 1:
        return strip_samples(rounds[0])
    return _combine(rounds)


def _failed(d) -> bool:
    return isinstance(d, dict) and any(k in d for k in FAILURE_KEYS)


def _combine(items: list, identical: bool | None = None):
    """``identical``: whether the rounds are known to be replays of the same work (None: unknown)."""
    dicts = [d for d in items if isinstance(d, dict)]
    if not dicts:
        return _combine_leaf(items)
    good = [d for d in dicts if not _failed(d)]
    if not good:
        return strip_samples(dicts[0])
    digested = all(DIGEST_KEY in d for d in good)
    if digested:
        identical = len({d[DIGEST_KEY] for d in good}) == 1
    keys: list = []
    for d in good:  # the union of keys, in first-seen order
        keys.extend(k for k in d if k not in keys)
    out: dict = {}
    spread: dict = {}
    measured = 0
    for key in keys:
        if key in (SAMPLES_KEY, DIGEST_KEY):
            continue
        present = [d[key] for d in good if key in d and d[key] is not None]
        if not present:
            out[key] = None
        elif key in PERCENTILE_KEYS and all(_is_number(v) for v in present):
            out[key] = float(statistics.median(present))
            spread[key] = [float(min(present)), float(max(present))]
            measured = max(measured, len(present))
        elif key == "max_us" and all(_is_number(v) for v in present):
            out[key] = float(max(present))
        else:
            out[key] = _combine(present, identical)
    if digested:
        out["identical_replays"] = identical
    if len(good) > 1 and all(SAMPLES_KEY in d for d in good) and identical is not None:
        out["replay_min"] = (replay_minimum([d[SAMPLES_KEY] for d in good]) if identical else
                             {"error": "the rounds computed different results, so they are not replays"})
    if spread:
        out["spread"] = spread
        out["rounds"] = measured
    failures = [d for d in dicts if _failed(d)]
    if failures:
        out["failed_rounds"] = len(failures)
        first = failures[0]
        out["error"] = first.get("error", first.get("unavailable"))
    return out


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _combine_leaf(values: list):
    if all(isinstance(v, bool) for v in values):
        return all(values)
    if all(v == values[0] for v in values):  # (keeps a count an int)
        return values[0]
    if all(_is_number(v) for v in values):
        return statistics.median(values)
    return values[0]
