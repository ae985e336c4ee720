"""``exoframe bench``'s passivity entry (exoframe.bench.passivity): its figures are the ports' own work."""

from __future__ import annotations

import numpy as np

from exoframe.bench.passivity import BLOCK, bench_passivity
from exoframe.bench.replay import DIGEST_KEY, SAMPLES_KEY
from exoframe.bench.rounds import combine_rounds


def test_bench_passivity_reports_wall_and_thread_cpu_figures_and_replays():
    a, b = bench_passivity(400), bench_passivity(400)
    for r in (a, b):
        assert set(r) == {"master_port", "slave_port", "both", "baseline", "both_cpu", "contact_rate"}
        for k in ("master_port", "slave_port", "both", "baseline", "contact_rate"):
            assert r[k]["n"] == 400 and 0.0 < r[k]["p50_us"] <= r[k]["p99_us"] <= r[k]["max_us"]
            assert len(r[k][SAMPLES_KEY]) == 400
        # both ports per call: the sum of the two samples, tick by tick
        assert np.allclose(r["both"][SAMPLES_KEY], r["master_port"][SAMPLES_KEY] + r["slave_port"][SAMPLES_KEY])
        assert r["both_cpu"]["n"] == 400 // BLOCK and r["both_cpu"]["block"] == BLOCK
        assert 0.0 <= r["both_cpu"]["p50_us"] <= r["both_cpu"]["p99_us"]
    # the same work every round (the inputs are fixed): equal digests, so --repeat takes a replay minimum
    assert a["both"][DIGEST_KEY] == b["both"][DIGEST_KEY] and a["both_cpu"][DIGEST_KEY] == b["both_cpu"][DIGEST_KEY]
    both = combine_rounds([a, b])["both"]
    assert both["replay_min"]["replays"] == 2
    assert both["replay_min"]["p50_us"] <= both["p50_us"] + 1e-9
