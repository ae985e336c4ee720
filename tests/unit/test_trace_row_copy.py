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
