"""Standard Denavit-Hartenberg forward kinematics of the AIMech arm, exactly as eq. (4):

    p_h = T_0 * T_1(q_1) * T_2(q_2) * ... * T_7(q_7) * p_7,      p_7 = [0, 0, 0, 1]^T

with ``T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`` and ``theta_i = q_i + THETA_OFFSET_RAD[i]``.
``T_0`` is the constant mounting of D-H frame 0 in the exo base frame (shoulder centre, x forward, y left,
z up), preceded by the passive scapular module's transform when its values are given.

The arm lengths are the D-H offsets ``d_3 = upper arm`` (J3-J4 spacing, along the humerus) and
``d_5 = forearm`` (J4-J5 spacing, along the forearm); ``a_7`` is the wrist-to-handle distance.

This module is pure numpy and deliberately independent of pinocchio: it is the reference the URDF/pinocchio
model is tested against (agreement to 1e-9), and the source the URDF builder takes its joint placements from.
It allocates and is not meant for the per-tick path (use :class:`exoframe.exo.model.ExoModel`).
"""

from __future__ import annotations

import math

import numpy as np

#: D-H link twist alpha_i, rad (i = 1..7); alpha_7 = pi turns the handle frame so that at the home posture it
#: is near the base frame's orientation (x forward along the hand, z up), far from the roll-pitch-yaw gimbal lock
ALPHA_RAD = (math.pi / 2, math.pi / 2, -math.pi / 2, math.pi / 2, -math.pi / 2, math.pi / 2, math.pi)
#: D-H link length a_i, m (a_7: wrist centre to the handle's grip centre)
HAND_M = 0.07
A_M = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, HAND_M)
#: joint-angle offsets, rad: theta_i = q_i + offset_i, so that q = 0 is the arm hanging straight down,
#: palm forward (anatomical position)
THETA_OFFSET_RAD = (0.0, math.pi / 2, -math.pi / 2, 0.0, 0.0, -math.pi / 2, 0.0)
#: indices (0-based) of the two D-H offsets set by the arm lengths
D_UPPER_ARM_INDEX = 2
D_FOREARM_INDEX = 4

#: T_0: D-H frame 0 in the exo base frame. z_0 = J1 axis = -y (flexion), x_0 = -z (down the hanging arm)
BASE_ROT = np.array([[0.0, 1.0, 0.0],
                     [0.0, 0.0, -1.0],
                     [-1.0, 0.0, 0.0]])

# --- passive scapular module (paper Fig. 5): 1 translational, 3 rotational, 2 ball-joint DOFs ---------
#: names in chain order (trunk to shoulder); values in m (elevation) and rad (the rest)
PASSIVE_JOINT_NAMES = ("scapula_elevation", "scapula_protraction", "scapula_upward_rotation", "scapula_tilt",
                       "scapula_ball_x", "scapula_ball_y")
#: joint type and axis (in its own frame) of each passive joint
PASSIVE_JOINT_KINDS = (("prismatic", (0.0, 0.0, 1.0)), ("revolute", (0.0, 0.0, 1.0)),
                       ("revolute", (1.0, 0.0, 0.0)), ("revolute", (0.0, 1.0, 0.0)),
                       ("revolute", (1.0, 0.0, 0.0)), ("revolute", (0.0, 1.0, 0.0)))
#: fixed translation (m) preceding each passive joint, from the trunk mount at the nominal shoulder centre:
#: the three rotations pivot about a point 0.16 m medial (+y, towards the sternum) of the shoulder; the
#: 2-DOF ball joint sits 0.04 m above the shoulder centre
PASSIVE_ORIGINS_M = ((0.0, 0.0, 0.0), (0.0, 0.16, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                     (0.0, -0.16, 0.04), (0.0, 0.0, 0.0))
#: fixed translation from the last passive joint to the shoulder centre (the base of T_0)
PASSIVE_TO_SHOULDER_M = (0.0, 0.0, -0.04)
PASSIVE_LOWER = (-0.03, -0.35, -0.35, -0.35, -0.3, -0.3)
PASSIVE_UPPER = (0.03, 0.35, 0.35, 0.35, 0.3, 0.3)


def dh_transform(theta_rad: float, d_m: float, a_m: float, alpha_rad: float) -> np.ndarray:
    """The standard D-H matrix ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` (4, 4)."""
    ct, st = math.cos(theta_rad), math.sin(theta_rad)
    ca, sa = math.cos(alpha_rad), math.sin(alpha_rad)
    return np.array([[ct, -st * ca, st * sa, a_m * ct],
                     [st, ct * ca, -ct * sa, a_m * st],
                     [0.0, sa, ca, d_m],
                     [0.0, 0.0, 0.0, 1.0]])


def d_m(upper_arm_m: float, forearm_m: float) -> tuple[float, ...]:
    """D-H offsets d_1..d_7, m, for the given segment lengths."""
    d = [0.0] * 7
    d[D_UPPER_ARM_INDEX] = upper_arm_m
    d[D_FOREARM_INDEX] = forearm_m
    return tuple(d)


def _axis_transform(kind: str, axis, value: float) -> np.ndarray:
    t = np.eye(4)
    ax = np.asarray(axis, dtype=float)
    if kind == "prismatic":
        t[:3, 3] = ax * value
    else:  # Rodrigues
        k = np.array([[0, -ax[2], ax[1]], [ax[2], 0, -ax[0]], [-ax[1], ax[0], 0]])
        t[:3, :3] = np.eye(3) + math.sin(value) * k + (1 - math.cos(value)) * (k @ k)
    return t


def _translation(xyz) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = xyz
    return t


def passive_transform(passive=None) -> np.ndarray:
    """Shoulder-centre frame in the exo base (trunk) frame for passive values (6,); identity at zero."""
    t = np.eye(4)
    vals = np.zeros(6) if passive is None else np.asarray(passive, dtype=float)
    for origin, (kind, axis), v in zip(PASSIVE_ORIGINS_M, PASSIVE_JOINT_KINDS, vals):
        t = t @ _translation(origin) @ _axis_transform(kind, axis, float(v))
    return t @ _translation(PASSIVE_TO_SHOULDER_M)


def base_transform(passive=None) -> np.ndarray:
    """T_0 of eq. (4): D-H frame 0 in the exo base frame (including the passive module)."""
    t0 = np.eye(4)
    t0[:3, :3] = BASE_ROT
    return passive_transform(passive) @ t0


def dh_frames(q_rad, upper_arm_m: float, forearm_m: float, passive=None) -> list[np.ndarray]:
    """D-H frames 0..7 in the exo base frame: ``[T_0, T_0 T_1, ..., T_0 T_1 ... T_7]`` (8 matrices)."""
    q = np.asarray(q_rad, dtype=float)
    if q.shape != (7,):
        raise ValueError(f"q_rad has shape {q.shape}; expected (7,)")
    d = d_m(upper_arm_m, forearm_m)
    frames = [base_transform(passive)]
    for i in range(7):
        frames.append(frames[-1] @ dh_transform(q[i] + THETA_OFFSET_RAD[i], d[i], A_M[i], ALPHA_RAD[i]))
    return frames


def fk_dh(q_rad, upper_arm_m: float, forearm_m: float, passive=None) -> np.ndarray:
    """End-effector (handle) transform (4, 4) in the exo base frame, eq. (4)."""
    return dh_frames(q_rad, upper_arm_m, forearm_m, passive)[-1]


def rpy_from_rotation(r: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw), rad, with ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (fixed axes x-y-z).

    pitch is in [-pi/2, pi/2]; at pitch = +-pi/2 (gimbal lock) roll is set to 0.
    """
    sp = -r[2, 0]
    pitch = math.atan2(sp, math.hypot(r[0, 0], r[1, 0]))
    if math.hypot(r[0, 0], r[1, 0]) < 1e-12:
        return 0.0, pitch, math.atan2(-r[0, 1], r[1, 1])
    return math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0])


def pose6_dh(q_rad, upper_arm_m: float, forearm_m: float, passive=None) -> np.ndarray:
    """The 6-vector [x, y, z, roll, pitch, yaw] (m, rad) of eq. (4)'s text."""
    t = fk_dh(q_rad, upper_arm_m, forearm_m, passive)
    return np.array([*t[:3, 3], *rpy_from_rotation(t[:3, :3])])
