"""Repeated benchmark rounds (`exoframe bench --repeat N`): the combination rule and the real command."""

import json
import os

import numpy as np
import pytest

from exoframe.bench.rounds import combine_rounds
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
        vals = {}
        for key in ("p50_us", "p99_us", "max_us"):
            vals[key] = []
            for r in rounds:
                d = r
                for k in path:
                    d = d[k]
                vals[key].append(d[key])
        for key in ("p50_us", "p99_us"):
            assert got[key] == pytest.approx(np.median(vals[key]))
            assert got["spread"][key] == pytest.approx([min(vals[key]), max(vals[key])])
        assert got["max_us"] == max(vals["max_us"])  # the worst case stays the worst case
        assert got["rounds"] == 5
    assert out["ticks"] == 500 and out["note"] == "x"


def test_other_numbers_are_medians_and_a_flag_holds_only_if_it_held_every_round():
    rounds = [{"ratio_p50": r, "meets_target": ok, "lost": n} for r, ok, n in
              ((2.0, True, 0), (3.0, False, 4), (2.5, True, 0))]
    out = combine_rounds(rounds)
    assert out == {"ratio_p50": 2.5, "meets_target": False, "lost": 0}
    same = combine_rounds([{"ticks": 300}, {"ticks": 300}])
    assert same["ticks"] == 300 and isinstance(same["ticks"], int)  # a count stays a count


def test_a_round_that_failed_is_counted_and_left_out_of_the_statistics():
    ok1, ok2 = {"p50_us": 1.0, "p99_us": 2.0}, {"p50_us": 3.0, "p99_us": 6.0}
    for rounds in ([{"a": ok1}, {"a": {"error": "boom"}}, {"a": ok2}],
                   [{"a": {"error": "boom"}}, {"a": ok1}, {"a": ok2}]):  # also when round 1 failed
        a = combine_rounds(rounds)["a"]
        assert a["p50_us"] == 2.0 and a["rounds"] == 2 and a["spread"]["p99_us"] == [2.0, 6.0]
        assert a["failed_rounds"] == 1 and a["error"] == "boom"
    every = combine_rounds([{"b": {"unavailable": "not installed"}}] * 2)
    assert every == {"b": {"unavailable": "not installed"}}


def test_unmeasured_values_are_left_out():
    rounds = [{"p50_us": None, "p99_us": None}, {"p50_us": 4.0, "p99_us": 8.0}]
    out = combine_rounds(rounds)
    assert out["p50_us"] == 4.0 and out["rounds"] == 1
    assert combine_rounds([{"p50_us": None}])["p50_us"] is None


def test_one_round_is_returned_as_measured():
    r = {"total": {"p50_us": 1.0, "p99_us": 2.0, "max_us": 3.0}}
    assert combine_rounds([r]) == r
    # without its per-sample arrays and digest (they are not printed)
    kept = {"total": {**r["total"], "samples_us": np.ones(3)}, "replay_digest": "ab"}
    assert combine_rounds([kept]) == r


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
    # each round's own numbers: the spread's ends are two of them, the physics step beside each
    rounds = out["tick_rounds"]
    assert len(rounds) == 2 and all(r["physics_p50_us"] > 0 and 0 < r["p50_us"] <= r["p99_us"] for r in rounds)
    assert sorted(r["p99_us"] for r in rounds) == out["total"]["spread"]["p99_us"]
    assert sorted(r["physics_p50_us"] for r in rounds) == out["physics"]["spread"]["p50_us"]
    # the rounds replay the same session (same digest), so each tick's minimum over them is reported; an
    # element-wise minimum is at most each round's sample, so its percentiles are at most the rounds' lowest
    assert out["identical_replays"] is True
    for d in [out["total"], out["framework_only"], out["physics"], *out["stages"].values()]:
        rm = d["replay_min"]
        assert rm["replays"] == 2 and 0 < rm["p50_us"] <= rm["p99_us"] <= rm["max_us"] <= d["max_us"]
        assert rm["p50_us"] <= d["spread"]["p50_us"][0] and rm["p99_us"] <= d["spread"]["p99_us"][0]


@pytest.mark.parametrize("bad", ["0", "101"])
def test_bench_command_rejects_a_repeat_outside_the_allowed_range(bad, capsys):
    assert main(["bench", "--ticks", "200", "--paced-seconds", "0", "--no-subsystems", "--repeat", bad]) == 2
    err = capsys.readouterr().err
    assert f"--repeat {bad}" in err and "1..100" in err


def test_a_single_round_is_reported_as_measured(capsys):
    assert main(["bench", "--ticks", "200", "--paced-seconds", "0", "--no-subsystems", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["repeat"] == 1 and "spread" not in out["total"] and "rounds" not in out["total"]
    assert "tick_rounds" not in out
    assert 0 < out["total"]["p50_us"] <= out["total"]["p99_us"] <= out["total"]["max_us"]


def test_the_ik_benchmarks_are_replays_too(capsys):
    """Newton IK and every mapping solve the same target stream in each round: a replay minimum per solve."""
    assert main(["bench", "--ticks", "200", "--paced-seconds", "0", "--repeat", "2", "--only", "mappings",
                 "--subsystem-n", "300", "--json"]) == 0
    ik = json.loads(capsys.readouterr().out)["subsystems"]["mappings"]
    entries = {"newton_ik": ik["newton_ik"], **ik["mappings"]}
    assert {"newton_ik", "scaled-pose", "placo-ik", "workspace"} <= set(entries)
    for name, d in entries.items():
        assert d["identical_replays"] is True, name
        rm = d["replay_min"]
        assert rm["replays"] == 2 and rm["p99_us"] <= d["spread"]["p99_us"][0], name


def test_the_paced_run_is_measured_with_each_wait(capsys):
    assert main(["bench", "--ticks", "200", "--paced-seconds", "0.3", "--no-subsystems", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    hybrid, busy = out["paced"], out["paced_busy_wait"]
    assert hybrid["busy_wait"] is False and hybrid["spin_us"] == pytest.approx(500.0)
    assert busy["busy_wait"] is True and busy["spin_us"] == pytest.approx(1000.0)
    for pc in (hybrid, busy):
        assert pc["ticks"] == 300 and 0 <= pc["miss_fraction"] <= 1
        assert 0 <= pc["lateness"]["p50_us"] <= pc["lateness"]["p99_us"] <= pc["lateness"]["max_us"]
    for pc in (hybrid, busy):  # the empty loop's share beside the run's (issue 32), from the same run
        assert pc["empty_loop_miss_fraction"] == pc["host_baseline"]["fraction"]
        assert pc["placement"]["loop_cpu"] is None
    assert "side_costs" not in out and "paced_placement" not in out  # a short bench skips them unless asked
    cpu = sorted(os.sched_getaffinity(0))[-1]
    assert main(["bench", "--ticks", "200", "--paced-seconds", "0.1", "--paced-wait", "busy", "--no-subsystems",
                 "--json", "--loop-cpu", str(cpu)]) == 0
    only = json.loads(capsys.readouterr().out)
    assert "paced" not in only and only["paced_busy_wait"]["busy_wait"] is True
    if len(os.sched_getaffinity(0)) > 1:
        assert only["paced_busy_wait"]["placement"]["loop_cpu"] == cpu
