"""Static calibration poses: inside the safety envelope, chosen so the stacked base regressor is well conditioned.

The envelope (stated, :func:`in_envelope`): every joint at least :data:`RANGE_MARGIN` of its range inside its
limits, and the nominal gravity torque at each joint at most :data:`GRAVITY_FRACTION_OF_RATED` of the motor's
rated torque (a pose the arm holds without heating a motor, with margin for the identified error).

The criterion is the 2-norm condition number of the stacked base regressor W_b: poses are added greedily
from random envelope candidates, each time the one that lowers cond(W_b) most (computed as
sqrt(cond(W_b^T W_b)) on the r x r normal matrix, regularised while rank-deficient).
"""

from __future__ import annotations

import numpy as np

from exoframe.exo.geometry import MOTOR_RATED_NM

RANGE_MARGIN = 0.15
GRAVITY_FRACTION_OF_RATED = 0.5
#: the candidates the greedy choice draws from
N_CANDIDATES = 300


def in_envelope(exo, q_rad) -> bool:
    """True when ``q_rad`` (7,) is inside the calibration envelope (see the module docstring)."""
    q = np.asarray(q_rad, dtype=float)
    span = exo.q_max_rad - exo.q_min_rad
    if np.any(q < exo.q_min_rad + RANGE_MARGIN * span) or np.any(q > exo.q_max_rad - RANGE_MARGIN * span):
        return False
    exo.update(q.copy())
    return bool(np.all(np.abs(exo.gravity_nm) <= GRAVITY_FRACTION_OF_RATED * np.array(MOTOR_RATED_NM)))


def envelope_poses(exo, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` random poses (n, 7) inside the envelope (uniform in the shrunk joint box, then the torque test)."""
    span = exo.q_max_rad - exo.q_min_rad
    lo, hi = exo.q_min_rad + RANGE_MARGIN * span, exo.q_max_rad - RANGE_MARGIN * span
    out = []
    for _ in range(200 * n):
        q = rng.uniform(lo, hi)
        if in_envelope(exo, q):
            out.append(q)
            if len(out) == n:
                return np.array(out)
    raise RuntimeError(f"only {len(out)} of {n} random poses fell inside the calibration envelope")


def well_conditioned_poses(exo, regressor, base, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` envelope poses (n, 7) chosen greedily to minimise cond(W_b) of their stacked base regressor."""
    cands = envelope_poses(exo, N_CANDIDATES, rng)
    blocks = [base.columns(regressor.at(q)) for q in cands]
    grams = [b.T @ b for b in blocks]
    r = base.rank
    acc = np.zeros((r, r))
    chosen: list[int] = []
    for _ in range(n):
        eps = 1e-9 * max(np.trace(acc), 1.0)
        best, best_c = -1, np.inf
        for i, g in enumerate(grams):
            if i in chosen:
                continue
            ev = np.linalg.eigvalsh(acc + g + eps * np.eye(r))
            c = ev[-1] / ev[0]
            if c < best_c:
                best, best_c = i, c
        chosen.append(best)
        acc += grams[best]
    return cands[chosen]
