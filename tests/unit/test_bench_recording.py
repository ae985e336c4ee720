"""The ``recording`` bench entry runs the three ways (no output dir, trace.csv alone, trace.csv + MCAP) in
interleaved rounds and reports each; a short run checks what it reports, never the timings."""

from pathlib import Path

import pytest

from exoframe.bench.recording import WAYS, bench_recording
from exoframe.profile import load_profile

DEMO = Path(__file__).resolve().parents[2] / "profiles/demo.toml"


def _light_profile(tmp_path):
    """The demo profile with the template's ideal arm and joint copy: the bench's bookkeeping, not physics."""
    text = DEMO.read_text().replace('name = "pybullet"\nconfig = { robot = "panda" }', 'name = "example-slave"')
    text = text.replace('name = "scaled-pose"', 'name = "joint-copy"')
    assert "example-slave" in text and "joint-copy" in text
    (tmp_path / "light.toml").write_text(text)
    return load_profile(str(tmp_path / "light.toml"))


def test_the_three_ways_are_reported_per_round(tmp_path):
    n, rounds = 100, 1
    out = bench_recording(n, _light_profile(tmp_path), rounds=rounds, handover_blocks=5)
    assert [w for w, _, _ in WAYS] == ["no_output", "csv", "mcap"]
    for run in ("sim_500hz", "paced_1khz"):
        for way, out_dir, mcap in WAYS:
            res = out[run][way]
            assert len(res["rounds"]) == rounds and res["ticks"] == rounds * n
            for r in res["rounds"]:
                assert r["ticks"] == n
                # trace.csv complete whenever there is an output dir; MCAP messages only with the log
                assert r["csv_rows"] == (n if out_dir else None)
                assert (r["messages"] > 0) == mcap
            assert res["deadline_misses"] == sum(r["deadline_misses"] for r in res["rounds"])
    for way, _, _ in WAYS:
        assert out["paced_misses"][way] == f"{out['paced_1khz'][way]['deadline_misses']} of {rounds * n}"
    sim = out["sim_500hz"]
    assert out["p50_ratio"] == pytest.approx(sim["mcap"]["p50_us"] / sim["no_output"]["p50_us"])
    for way in ("csv", "mcap"):
        h = out["handover"][way]
        assert h["blocks"] == 5 and 0 < h["p50_us"] <= h["p99_us"]


def test_rounds_out_of_range_are_refused():
    with pytest.raises(ValueError, match="rounds 0: allowed 1..20"):
        bench_recording(100, load_profile(DEMO), rounds=0)
