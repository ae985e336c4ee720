"""The trace's row copy (runs of adjacent columns, one ``np.concatenate`` each) puts every station value in the
column its name says: checked column by column against the stations' arrays, filled with distinct values."""

import numpy as np
import pytest

from exoframe.profile import load_profile
from exoframe.runtime import RunOptions, build_session
from exoframe.runtime.trace import TraceWriter, _contiguous_runs


@pytest.fixture(scope="module")
def session():
    return build_session(load_profile("profiles/demo.toml"), RunOptions(duration_s=0.1, clock="sim", record=False))


def test_every_copied_column_holds_its_stations_value(session):
    m, s = session.master, session.slave
    rng = np.random.default_rng(3)
    named = {"q_h_": (m.exo.joint_names, m.state.q_rad), "tau_h_": (m.exo.joint_names, m.tau_cmd),
             "dq_h_": (m.exo.joint_names, m.state.dq_rad_s), "q_d_": (m.exo.joint_names, m.fout.q_d_rad),
             "q_r_": (s.slave.joint_names, s.state.q_rad), "dq_r_": (s.slave.joint_names, s.state.dq_rad_s),
             "q_c_": (s.slave.joint_names, s.q_cmd), "dq_c_": (s.slave.joint_names, s.dq_cmd)}
    for _, arr in named.values():
        arr[:] = rng.normal(size=arr.shape)
    s.state.wrench_n[:] = rng.normal(size=6)
    m.exo.ee_pos_m[:] = rng.normal(size=3)
    t = TraceWriter(4, m, s)
    t.record(0.25)
    row = t.rows()[0]
    for prefix, (names, arr) in named.items():
        got = [row[t.index[prefix + n]] for n in names]
        np.testing.assert_array_equal(got, arr, err_msg=prefix)
    np.testing.assert_array_equal([row[t.index[c]] for c in ("f_x", "f_y", "f_z", "m_x", "m_y", "m_z")],
                                  s.state.wrench_n)
    np.testing.assert_array_equal([row[t.index[c]] for c in ("ee_h_x", "ee_h_y", "ee_h_z")], m.exo.ee_pos_m)
    assert row[t.index["t_s"]] == 0.25


def test_runs_join_only_adjacent_spans_and_refuse_a_wrong_shape():
    a, b, c = np.arange(2.0), np.arange(3.0), np.arange(1.0)
    runs = _contiguous_runs([(slice(5, 6), c), (slice(0, 2), a), (slice(2, 5), b), (slice(7, 8), c)])
    assert [(r.start, r.stop, len(srcs)) for r, srcs in runs] == [(0, 6, 3), (7, 8, 1)]
    with pytest.raises(ValueError, match="shape"):
        _contiguous_runs([(slice(0, 3), a)])


def test_the_compiled_gather_copies_what_numpy_indexing_gives():
    """From the sources' addresses, strided views and a reversed-then-copied array included, against numpy's
    own slicing (the independent reference); a zero-length source is left out of the table."""
    from exoframe._kernels.trace_row import gather_row
    from exoframe.runtime.trace import _gather_table

    rng = np.random.default_rng(11)
    big = rng.normal(size=(4, 9))
    sources = [rng.normal(size=7), big[:, 2], big[1, ::3], np.ascontiguousarray(rng.normal(size=5)[::-1]),
               np.empty(0), big.ravel()[5:6]]
    pairs, col = [], 3
    for src in sources:
        pairs.append((slice(col, col + src.shape[0]), src))
        col += src.shape[0] + 1  # a gap column the gather must leave alone
    table = _gather_table(pairs)
    assert table.shape == (5, 4)  # the empty source has no row
    row = np.full(col + 2, -1.0)
    gather_row(row, table)
    want = np.full(col + 2, -1.0)
    for dst, src in pairs:
        want[dst] = src
    np.testing.assert_array_equal(row, want)


@pytest.mark.parametrize("bad", [np.zeros(3, np.float32), np.zeros((3, 1)), np.zeros(6)[::-2], [0.0, 1.0, 2.0]])
def test_a_source_the_gather_cannot_read_falls_back_to_concatenate(bad):
    from exoframe.runtime.trace import _gather_table

    assert _gather_table([(slice(0, 2), np.zeros(2)), (slice(2, 5), bad)]) is None


def test_the_gather_and_the_concatenate_fallback_record_the_same_row(session):
    m, s = session.master, session.slave
    rng = np.random.default_rng(5)
    m.state.q_rad[:] = rng.normal(size=m.state.q_rad.shape)
    s.state.wrench_n[:] = rng.normal(size=6)
    t = TraceWriter(4, m, s)
    assert t._table is not None
    t.record(0.5, 12.0, 3.0)
    t._table = None  # the fallback path
    t.record(0.5, 12.0, 3.0)
    rows = t.rows()
    np.testing.assert_array_equal(rows[0], rows[1])
