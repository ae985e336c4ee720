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
