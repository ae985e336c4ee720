"""Coulomb + viscous friction per joint from slow constant-velocity sweeps, there and back.

At constant speed v the joint's torque is tau(q) = G(q) + C(q, dq) dq + f(v), with f(v) = c sign(v) + b v.
Sweeping the same stretch both ways, at matching positions the gravity and the centripetal term (even in the
speed) are equal and the friction is opposite, so (tau_fwd(q) - tau_bwd(q)) / 2 = c + b |v| whatever the
gravity model. Two or more speeds give c and b by least squares.
"""

from __future__ import annotations

import numpy as np


def half_difference(fwd: np.ndarray, bwd: np.ndarray) -> tuple[float, float]:
    """(mean (tau_fwd - tau_bwd) / 2 over the common stretch, mean |speed|) from (q, dq, tau) samples of a
    sweep there (``fwd``) and back (``bwd``); the backward torque is interpolated at the forward positions."""
    qb, tb = bwd[:, 0], bwd[:, 2]
    order = np.argsort(qb)
    qb, tb = qb[order], tb[order]
    inside = (fwd[:, 0] > qb[0]) & (fwd[:, 0] < qb[-1])
    if inside.sum() < 10:
        raise ValueError(f"the sweeps there and back share only {int(inside.sum())} positions")
    d = 0.5 * (fwd[inside, 2] - np.interp(fwd[inside, 0], qb, tb))
    speed = 0.5 * (np.abs(fwd[:, 1]).mean() + np.abs(bwd[:, 1]).mean())
    return float(abs(d.mean())), float(speed)


def fit_coulomb_viscous(speeds, friction_nm) -> tuple[float, float]:
    """(c N m, b N m s/rad) of f = c + b v through the (speed, friction) points, least squares."""
    v = np.asarray(speeds, dtype=float)
    f = np.asarray(friction_nm, dtype=float)
    a = np.column_stack([np.ones_like(v), v])
    (c, b), *_ = np.linalg.lstsq(a, f, rcond=None)
    return float(c), float(b)
