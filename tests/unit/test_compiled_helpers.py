"""Shared compiled helpers (exoframe.compiled)."""

import numpy as np


def test_all_finite_flags_nan_and_both_infinities():
    from exoframe.compiled import all_finite

    a = np.linspace(-1e300, 1e300, 7)
    assert all_finite(a)
    for bad in (np.nan, np.inf, -np.inf):
        b = a.copy()
        b[6] = bad
        assert not all_finite(b)
    assert all_finite(np.zeros(0))


def test_cholesky_solve_matches_numpy_and_refuses_an_indefinite_matrix():
    from exoframe.compiled import cholesky_solve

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
