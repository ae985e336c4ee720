"""Issue 31: a cut-off recording (a SIGKILLed run, or a file cut at any byte) is read by exoframe's own tools up
to its last whole record, each saying what was cut; ``exoframe record recover`` writes a clean copy that every
``mcap`` reader opens."""

from pathlib import Path

import numpy as np
import pytest
from killed_runs import kill, start_run, ticked_s
from mcap.reader import make_reader

from exoframe.cli.main import main
from exoframe.profile import load_profile
from exoframe.recording.reader import Recording
from exoframe.recording.recover import scan
from exoframe.runtime import RunOptions, build_session

ROOT = Path(__file__).resolve().parents[2]
DEMO = str(ROOT / "profiles/demo.toml")


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    """A whole 0.4 s sim-clock recording and its trace.csv rows."""
    out = tmp_path_factory.mktemp("whole")
    s = build_session(load_profile(DEMO), RunOptions(duration_s=0.4, rate_hz=500.0, out_dir=str(out)))
    s.run()
    s.trace.close()
    return out / "run.mcap", np.loadtxt(out / "trace.csv", delimiter=",", skiprows=1)


def _chunk_ends(path):
    with open(path, "rb") as f:
        summ = make_reader(f).get_summary()
    return sorted(ci.chunk_start_offset + ci.chunk_length for ci in summ.chunk_indexes)


def _check_cut_file(path, trace_rows, capsys, tmp_path):
    """record info / export / recover on a cut file: each says what was cut; export's rows are the trace's."""
    capsys.readouterr()
    assert main(["record", "info", "--json", str(path)]) == 0
    io = capsys.readouterr()
    assert "truncated recording" in io.err and "bytes after the last whole record cut" in io.err, io.err
    import json

    info = json.loads(io.out)
    assert info["truncated"]["cut_bytes"] >= 0 and info["truncated"]["kept_bytes"] <= path.stat().st_size
    csv = tmp_path / "cut.csv"
    assert main(["record", "export", str(path), "--csv", str(csv)]) == 0
    assert "truncated recording" in capsys.readouterr().err
    rows = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
    assert len(rows) == info["ticks"] > 0
    # the readable rows are the run's own first rows (their times, to the MCAP's ns)
    np.testing.assert_allclose(rows[:, 0], trace_rows[: len(rows), 0], rtol=1e-8, atol=1e-9)  # ns log times
    header = csv.read_text().splitlines()[0].split(",")
    q_r = [i for i, c in enumerate(header) if c.startswith("q_r_")]
    assert q_r
    np.testing.assert_allclose(rows[:, q_r], trace_rows[: len(rows), q_r], rtol=1e-8, atol=1e-12)
    clean = tmp_path / "clean.mcap"
    assert main(["record", "recover", str(path), "-o", str(clean)]) == 0
    assert f"wrote {clean}" in capsys.readouterr().out
    with open(clean, "rb") as f:  # a whole file: the seeking reader reads its summary and every message
        r = make_reader(f, validate_crcs=True)
        assert r.get_summary().statistics.message_count == sum(1 for _ in r.iter_messages())
    assert Recording(clean).truncated is None and Recording(clean).info()["ticks"] == info["ticks"]
    return info


@pytest.mark.parametrize("where", ["mid-chunk", "chunk-end", "in-summary"])
def test_a_file_cut_anywhere_reads_up_to_its_last_whole_record(whole, where, capsys, tmp_path):
    path, trace_rows = whole
    data = path.read_bytes()
    ends = _chunk_ends(path)
    at = {"mid-chunk": (ends[len(ends) // 2 - 1] + ends[len(ends) // 2]) // 2, "chunk-end": ends[len(ends) // 2],
          "in-summary": len(data) - 30}[where]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:at])
    info = _check_cut_file(cut, trace_rows, capsys, tmp_path)
    s = scan(cut)
    assert s.kept_bytes <= at and not s.complete
    if where == "in-summary":  # every message was before the cut
        assert info["ticks"] == len(trace_rows)
    else:
        assert 0 < info["ticks"] < len(trace_rows)


@pytest.mark.parametrize("kill_after_s", [0.3, 1.2])
def test_a_sigkilled_run_is_read_by_record_info_export_and_recover(kill_after_s, tmp_path, capsys):
    out = tmp_path / "run"
    proc = start_run(out, tmp_path)
    try:
        ticked_s(out / "trace.csv", until_s=kill_after_s, timeout_s=60.0)
    finally:
        # the writer process sees its channel end, writes what it was handed and exits: waited for (a quiet
        # file for 1 s was not enough beside a load of 10). It finishes at its main thread's normal priority,
        # not in its lowered worker, which beside a load of 5 took 2-6 s and beside 10 over a minute: 0.4-0.8 s
        # now at load 5, so 60 s is far above it (the bound fails as "still ran 60 s later")
        kill(proc, wait_children_s=60.0)
    trace_rows = np.loadtxt(out / "trace.csv", delimiter=",", skiprows=1, ndmin=2)
    info = _check_cut_file(out / "run.mcap", trace_rows, capsys, tmp_path)
    # the writer flushes every 100 ms of session time: at most ~0.2 s of ticks before the kill are lost
    assert info["ticks"] / 500.0 >= kill_after_s - 0.25, (info["ticks"], kill_after_s)


def test_record_recover_refuses_bad_input_and_leaves_nothing(whole, tmp_path, capsys):
    path, _ = whole
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"not an mcap file at all")
    header_only = tmp_path / "header.mcap"
    header_only.write_bytes(path.read_bytes()[:20])
    for src, what in ((garbage, "not an MCAP file (bad magic); nothing written"),
                      (header_only, "its readable part is not an exoframe recording"),
                      (tmp_path / "missing.mcap", "no such recording")):
        capsys.readouterr()
        assert main(["record", "recover", str(src)]) == 2
        err = capsys.readouterr().err
        assert str(src) in err and what in err and err.count("\n") == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["garbage.mcap", "header.mcap"]  # nothing written
    copy = tmp_path / "copy.mcap"
    copy.write_bytes(path.read_bytes())
    assert main(["record", "recover", str(copy), "-o", str(copy)]) == 2  # never over its own source
    assert "must not overwrite" in capsys.readouterr().err and copy.read_bytes() == path.read_bytes()
