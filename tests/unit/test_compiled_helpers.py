"""Shared compiled helpers (exoframe._kernels.common)."""

import numpy as np


def test_all_finite_flags_nan_and_both_infinities():
    from exoframe._kernels.common import all_finite

    a = np.linspace(-1e300, 1e300, 7)
    assert all_finite(a)
    for bad in (np.nan, np.inf, -np.inf):
        b = a.copy()
        b[6] = bad
        assert not all_finite(b)
    assert all_finite(np.zeros(0))


def test_cholesky_solve_matches_numpy_and_refuses_an_indefinite_matrix():
    from exoframe._kernels.common import cholesky_solve

    rng = np.random.default_rng(9)
    for r in (3, 6):
        j = rng.normal(size=(r, 7))
        spd = j @ j.T + 1e-6 * np.eye(r)
        b = rng.normal(size=r)
        a = np.zeros((6, 8))
        a[:r, :r] = np.tril(spd)  # only the lower triangle is given: the solve must not read the upper one
        y = np.zeros(r)
        assert cholesky_solve(a, r, b, y)
        np.testing.assert_allclose(y, np.linalg.solve(spd, b), rtol=1e-9, atol=1e-12)
    indefinite = np.array([[1.0, 0.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]])  # [[1, 2], [2, 1]] block
    assert not cholesky_solve(indefinite, 3, np.ones(3), np.zeros(3))


def test_entry_computes_what_the_dispatcher_computes_and_refuses_what_it_cannot_take():
    import numba as nb
    import pytest

    from exoframe._kernels.common import all_finite, entry
    from exoframe._kernels.master_envelope import envelope_pass

    fast = entry(all_finite)
    a = np.linspace(-1.0, 1.0, 7)
    assert fast(a) and fast(a[::2])  # strided views too
    a[3] = np.nan
    assert not fast(a)
    # unboxing still refuses a non-array and another item size (never a read out of bounds)
    for bad in ([0.0, 1.0], np.zeros(3, dtype=np.float32), 1.0):
        with pytest.raises(TypeError):
            fast(bad)
    # a pass with many arguments: the entry and the dispatcher give the same outputs
    args = [np.random.default_rng(1).normal(size=7), np.random.default_rng(2).normal(size=7),
            np.random.default_rng(3).normal(size=7) * 30]
    outs = []
    for fn in (envelope_pass, entry(envelope_pass)):
        rng = np.random.default_rng(4)  # the same compensation for both
        # rows DDQ_EST, DQ_PREV, W_V, W_A; a 5-speed fit window
        tau_out, state = np.zeros(7), np.vstack([np.zeros(7), args[1] * 0.9, np.full(7, 0.5), np.full(7, 0.2)])
        hist = np.outer(np.linspace(0.5, 0.9, 5), args[1])
        coef, ring = np.linspace(100.0, -100.0, 5), np.array([2], dtype=np.int64)
        par = np.vstack([np.full(7, 20.0), np.full(7, 2.0), np.full(7, 1.5), np.full(7, 2.0), np.full(7, 3.6),
                         np.full(7, 3.0), np.full(7, 1.6), np.full(7, 0.5)])
        status = fn(*args, rng.normal(size=7), tau_out, par, state, hist, coef, ring, True, 0.2, 0.04,
                    500.0)
        outs.append((status, tau_out, state, hist, ring))
    assert outs[0][0] == outs[1][0]
    for x, y in zip(outs[0][1:], outs[1][1:]):
        np.testing.assert_array_equal(x, y)
    # only functions compiled for one signature have one entry
    lazy = nb.njit(lambda x: x + 1)
    with pytest.raises(TypeError, match="exactly one signature"):
        entry(lazy)
    with pytest.raises(TypeError, match="exactly one signature"):
        entry(np.sum)


def test_float64_shaped_accepts_only_float64_arrays_of_the_shape():
    from exoframe._kernels.common import float64_shaped

    a = np.zeros(3)
    assert float64_shaped((3,), a) and float64_shaped((3,), a, np.zeros(6)[::2], a.copy(), a)
    assert float64_shaped((2, 2), np.zeros((2, 2)))
    for bad in ([0.0] * 3, np.zeros(3, dtype=np.int64), np.zeros(3, dtype=np.float32), 0.5, np.zeros(2),
                np.zeros(4), np.zeros((3, 1)), np.zeros((1, 3))):
        assert not float64_shaped((3,), bad)
        assert not float64_shaped((3,), a, a, a, bad)
        assert not float64_shaped((3,), a, bad)
