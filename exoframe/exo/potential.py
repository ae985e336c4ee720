"""Potential-energy form of the gravity load, eq. (2)-(3), computed from the D-H chain and the mass table.

    P(q) = sum_i m_i g^T p_ci(q),   p_ci(q) = p_0i(q) + R_0i(q) r_ci,   G(q) = dP/dq

with g = (0, 0, +9.81) m/s^2 (P grows with height) and r_ci each body's COM in its own link frame. This is
independent of pinocchio (pure numpy, eq. 4's D-H frames), so the tests use its numerical gradient as the
reference for :meth:`ExoModel.gravity`. Not for the per-tick path.
"""

from __future__ import annotations

import numpy as np

from exoframe.exo import dh
from exoframe.exo.mass_properties import ARM_BODIES

G_MPS2 = 9.81


def _rz(theta: float) -> np.ndarray:
    t = np.eye(4)
    c, s = np.cos(theta), np.sin(theta)
    t[:2, :2] = [[c, -s], [s, c]]
    return t


def body_frames(q_rad, upper_arm_m: float, forearm_m: float, passive=None) -> dict[str, np.ndarray]:
    """Each arm body's link frame (4, 4) in the exo base frame, from the D-H frames (see mass_properties)."""
    q = np.asarray(q_rad, dtype=float)
    f = dh.dh_frames(q, upper_arm_m, forearm_m, passive)
    out = {}
    for k in range(7):  # link_k+1 = D-H frame k rotated by theta_k+1
        out[f"link_{k + 1}"] = f[k] @ _rz(q[k] + dh.THETA_OFFSET_RAD[k])
    slide = np.eye(4)
    slide[2, 3] = upper_arm_m
    out["upper_arm_slider"] = out["link_3"] @ slide
    slide = np.eye(4)
    slide[2, 3] = forearm_m
    out["forearm_slider"] = out["link_5"] @ slide
    return out


def com_positions_m(q_rad, upper_arm_m: float, forearm_m: float, passive=None) -> list[tuple[float, np.ndarray]]:
    """(mass kg, p_ci (3,) m) for every arm body, eq. (3)."""
    frames = body_frames(q_rad, upper_arm_m, forearm_m, passive)
    res = []
    for b in ARM_BODIES:
        t = frames[b.link]
        res.append((b.mass_kg, t[:3, 3] + t[:3, :3] @ np.asarray(b.com_m)))
    return res


def potential_energy_j(q_rad, upper_arm_m: float, forearm_m: float, passive=None) -> float:
    """P(q) of eq. (2), J (zero at the base frame's height)."""
    return float(sum(m * G_MPS2 * p[2] for m, p in com_positions_m(q_rad, upper_arm_m, forearm_m, passive)))


def gravity_from_potential_nm(q_rad, upper_arm_m: float, forearm_m: float, passive=None,
                              h: float = 1e-6) -> np.ndarray:
    """G(q) = dP/dq (7,), N m, by central differences of :func:`potential_energy_j`."""
    q = np.asarray(q_rad, dtype=float)
    g = np.zeros(7)
    for k in range(7):
        dq = np.zeros(7)
        dq[k] = h
        g[k] = (potential_energy_j(q + dq, upper_arm_m, forearm_m, passive)
                - potential_energy_j(q - dq, upper_arm_m, forearm_m, passive)) / (2 * h)
    return g
