"""Matrix exponential by scaling and squaring with a Taylor series (set-up time only, never per tick).

Kept here so the control law depends on numpy alone; the tests check it against ``scipy.linalg.expm``.
"""

from __future__ import annotations

import numpy as np


def expm(a: np.ndarray, terms: int = 24) -> np.ndarray:
    """exp(a) for a square matrix: scale to norm <= 0.5, sum ``terms`` Taylor terms, square back."""
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise ValueError(f"expm needs a square matrix, got shape {a.shape}")
    norm = np.linalg.norm(a, ord=1)
    squarings = max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0.5 else 0
    scaled = a / (2.0 ** squarings)
    result = np.eye(a.shape[0])
    term = np.eye(a.shape[0])
    for k in range(1, terms + 1):
        term = term @ scaled / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result
