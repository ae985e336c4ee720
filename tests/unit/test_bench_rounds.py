"""Repeated benchmark rounds (`exoframe bench --repeat N`): the combination rule and the real command."""

import json

import numpy as np
import pytest

from exoframe.bench_rounds import combine_rounds
from exoframe.cli.main import main


def _round(rng):
    a, b = sorted(rng.uniform(1, 100, 2))
    c, d = sorted(rng.uniform(1, 100, 2))
    return {"total": {"p50_us": a, "p99_us": b, "max_us": b + 1}, "ticks": 500,
            "stages": {"map": {"p50_us": c, "p99_us": d, "max_us": d}}, "note": "x"}


def test_each_percentile_is_the_median_over_rounds_with_its_range():
    rng = np.random.default_rng(3)
    rounds = [_round(rng) for _ in range(5)]
    out = combine_rounds(rounds)
    for path in (("total",), ("stages", "map")):
        got = out
        for k in path:
            got = got[k]
        for key in ("p50_us", "p99_us", "max_us"):
            vals = []
            for r in rounds:
                d = r
                for k in path:
                    d = d[k]
                vals.append(d[key])
            assert got[key] == pytest.approx(np.median(vals))
            assert got["spread"][key] == pytest.approx([min(vals), max(vals)])
        assert got["rounds"] == 5
    assert out["ticks"] == 500 and out["note"] == "x"  # other leaves: the first round's


def test_a_key_missing_from_some_rounds_is_combined_over_the_rounds_that_have_it():
    rounds = [{"a": {"p50_us": 1.0, "p99_us": 2.0}}, {"b": {"error": "boom"}},
              {"a": {"p50_us": 3.0, "p99_us": 6.0}}]
    out = combine_rounds(rounds)
    assert out["a"]["p50_us"] == 2.0 and out["a"]["rounds"] == 2
    assert out["a"]["spread"]["p99_us"] == [2.0, 6.0]
    assert "b" not in out  # only the first round's keys, as the result keeps its shape


def test_no_rounds_is_an_error():
    with pytest.raises(ValueError, match="at least one round"):
        combine_rounds([])


def test_bench_command_repeats_and_reports_the_spread(capsys):
    assert main(["bench", "--ticks", "200", "--paced-seconds", "0", "--no-subsystems", "--repeat", "2",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["repeat"] == 2
    for d in [out["total"], out["framework_only"], *out["stages"].values()]:
        lo, hi = d["spread"]["p99_us"]
        assert d["rounds"] == 2 and 0 < lo <= d["p99_us"] <= hi
        assert d["spread"]["p50_us"][0] <= d["p50_us"] <= d["p99_us"] <= d["max_us"]
    assert out["framework_only"]["p50_us"] < out["total"]["p50_us"]


@pytest.mark.parametrize("bad", ["0", "101"])
def test_bench_command_rejects_a_repeat_outside_the_allowed_range(bad, capsys):
    assert main(["bench", "--ticks", "200", "--paced-seconds", "0", "--no-subsystems", "--repeat", bad]) == 2
    err = capsys.readouterr().err
    assert f"--repeat {bad}" in err and "1..100" in err
