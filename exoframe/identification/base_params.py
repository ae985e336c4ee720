"""The identifiable base parameters of a regressor (Gautier and Khalil's minimal parameter sets).

Some columns of the stacked static regressor W are zero (a parameter gravity never sees) or linear
combinations of others (two bodies whose masses only ever act together). QR with column pivoting,
W P = Q R, orders the columns by how much each adds: the first r (|R_kk| > rtol |R_11|) are independent, the
rest W_dep = W_ind K with K = R_11^-1 R_12. Then W theta = W_ind theta_b with the base parameters
theta_b = theta_ind + K theta_dep: what the data can determine (Gautier, "Numerical calculation of the base
inertial parameters of robots", J. Robotic Systems 8(4), 1991; Gautier and Khalil, "Direct calculation of
minimum set of inertial parameters of serial robots", IEEE T-RA 6(3), 1990).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

#: a pivot below this fraction of the largest is a dependent column
RANK_RTOL = 1e-8


@dataclass(frozen=True)
class BaseSet:
    """The base parameters of an n-parameter model: theta_b = theta[independent] + K theta[dependent]."""

    independent: np.ndarray  # (r,) column indices
    dependent: np.ndarray    # (n - r,)
    K: np.ndarray            # (r, n - r)

    @property
    def rank(self) -> int:
        """The number r of base parameters."""
        return len(self.independent)

    def projection(self) -> np.ndarray:
        """A (r, n) with theta_b = A theta."""
        n = len(self.independent) + len(self.dependent)
        a = np.zeros((self.rank, n))
        a[:, self.independent] = np.eye(self.rank)
        a[:, self.dependent] = self.K
        return a

    def project(self, theta) -> np.ndarray:
        """theta_b (r,) of a full parameter vector ``theta`` (n,)."""
        return self.projection() @ np.asarray(theta, dtype=float)

    def columns(self, w) -> np.ndarray:
        """W_b: the independent columns of a regressor ``w`` (rows, n)."""
        return np.asarray(w)[:, self.independent]

    def lift(self, theta_b, theta_ref, scale) -> np.ndarray:
        """The full vector closest to ``theta_ref`` (in the norm of ``theta / scale``) whose base parameters are
        ``theta_b``: theta_ref + D pinv(A D) (theta_b - A theta_ref), D = diag(scale). Any vector with these
        base parameters gives the same static torques."""
        a = self.projection()
        d = np.asarray(scale, dtype=float)
        e = np.asarray(theta_b, dtype=float) - a @ theta_ref
        return np.asarray(theta_ref, dtype=float) + d * (np.linalg.pinv(a * d) @ e)


def base_set(w, rtol: float = RANK_RTOL) -> BaseSet:
    """The base set of the stacked regressor ``w`` (rows, n), from QR with column pivoting."""
    w = np.asarray(w, dtype=float)
    _, r, perm = scipy.linalg.qr(w, mode="economic", pivoting=True)
    diag = np.abs(np.diag(r))
    rank = int(np.sum(diag > rtol * diag[0])) if diag.size and diag[0] > 0 else 0
    k = scipy.linalg.solve_triangular(r[:rank, :rank], r[:rank, rank:]) if rank else np.zeros((0, w.shape[1]))
    return BaseSet(np.array(perm[:rank]), np.array(perm[rank:]), k)


def condition_number(w_b) -> float:
    """The 2-norm condition number sigma_max / sigma_min of a (base) regressor; inf when rank-deficient."""
    s = np.linalg.svd(np.asarray(w_b, dtype=float), compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")
