"""exoframe bench --cli's figures: each ratio is the median of the rounds' own ratios, printed with its seconds."""

import pytest

from exoframe.bench.cli_startup import format_cli, summarize


def _round(bare, help_s, run_s, wall):
    return {"bare_s": bare, "help_s": help_s, "run_s": run_s, "loop_wall_s": wall,
            "help_ratio": help_s / bare, "run_ratio": run_s / wall}


def test_medians_are_per_round_ratios():
    rounds = [_round(0.05, 0.15, 3.0, 1.0), _round(0.10, 0.20, 6.0, 1.5), _round(0.06, 0.30, 2.0, 0.5)]
    m = summarize(rounds)
    assert m["help_ratio"] == pytest.approx(3.0)  # ratios 3, 2, 5 -> 3 (not median/median 0.2/0.06)
    assert m["run_ratio"] == pytest.approx(4.0)  # 3, 4, 4 -> 4
    assert m["bare_s"] == 0.06 and m["run_s"] == 3.0
    text = format_cli({"duration_s": 4.0, "rounds": rounds, "median": m})
    assert "medians of 3" in text and "3.00x" in text and "4.00x" in text and "3.00 s" in text
