"""The replay minimum (`exoframe.bench.replay`): each sample's minimum over identical benchmark rounds."""

import numpy as np
import pytest

from exoframe.bench.replay import digest, replay_minimum, strip_samples
from exoframe.bench.rounds import combine_rounds


def _rounds_with_interference(rng, n=4000, r=5, hit=0.2):
    """Rounds of the same work (``cost``) with interference added to a random ``hit`` fraction of samples."""
    cost = rng.uniform(50.0, 60.0, n)
    cost[rng.choice(n, n // 50, replace=False)] += 30.0  # 2 % of the work is heavier (e.g. more IK steps)
    rounds = []
    for _ in range(r):
        noise = np.where(rng.random(n) < hit, rng.exponential(200.0, n), 0.0)
        rounds.append(cost + noise)
    return cost, rounds


def test_the_minimum_over_replays_recovers_the_work_where_some_round_was_undisturbed():
    rng = np.random.default_rng(7)
    cost, rounds = _rounds_with_interference(rng)
    out = replay_minimum(rounds)
    clean = np.min(np.vstack(rounds) > cost + 1e-9, axis=0) == 0  # some round saw the bare cost
    assert clean.mean() > 0.99  # 0.2**5 of the samples were disturbed in every round
    assert out["replays"] == 5
    assert out["p50_us"] == pytest.approx(np.percentile(cost, 50), abs=0.5)
    assert out["p99_us"] == pytest.approx(np.percentile(cost, 99), abs=1.0)  # the heavier work is kept
    raw_p99 = np.median([np.percentile(x, 99) for x in rounds])
    assert raw_p99 > out["p99_us"] + 100  # what one round's p99 reports: the interference


def test_rounds_that_are_not_replays_are_refused():
    with pytest.raises(ValueError, match="at least 2 rounds"):
        replay_minimum([np.ones(3)])
    with pytest.raises(ValueError, match=r"different lengths \[3, 4\]"):
        replay_minimum([np.ones(3), np.ones(4)])


def test_combine_reports_the_minimum_only_for_rounds_with_the_same_digest():
    rng = np.random.default_rng(1)
    _, rounds = _rounds_with_interference(rng, n=500, r=3)

    def bench(x, dig):
        d = {"total": {"p50_us": float(np.median(x)), "p99_us": float(np.percentile(x, 99)),
                       "max_us": float(x.max()), "samples_us": x}}
        if dig is not None:
            d["replay_digest"] = dig
        return d

    same = combine_rounds([bench(x, "aa") for x in rounds])
    assert same["identical_replays"] is True
    assert same["total"]["replay_min"] == replay_minimum(rounds)
    assert "samples_us" not in same["total"] and "replay_digest" not in same
    differ = combine_rounds([bench(x, d) for x, d in zip(rounds, ("aa", "aa", "bb"))])
    assert differ["identical_replays"] is False and "not replays" in differ["total"]["replay_min"]["error"]
    unknown = combine_rounds([bench(x, None) for x in rounds])  # no digest: nothing vouches for them
    assert "replay_min" not in unknown["total"]


def test_digest_tells_different_results_apart():
    a = np.linspace(0.0, 1.0, 7)
    b = a.copy()
    b[3] += 1e-15
    assert digest(a) == digest(a.copy()) and digest(a) != digest(b)
    assert digest(a, a) != digest(a)


def test_strip_samples_leaves_the_printed_numbers():
    d = {"x": {"p50_us": 1.0, "samples_us": np.ones(2)}, "l": [{"samples_us": 1, "n": 2}], "replay_digest": "z"}
    assert strip_samples(d) == {"x": {"p50_us": 1.0}, "l": [{"n": 2}]}
