"""A serial chain of revolute joints taken from a pinocchio model, evaluated in one compiled pass.

Public: :func:`chain_from_arm` / :func:`chain_from_model` (read the chain), :func:`chain_in_frame` (re-root
it), :func:`chain_inertials`, :func:`kinematics_work`, and :class:`ChainPose` (the end-effector pose of the
chain, with a per-tick call bound once to its arrays). The compiled passes are private
(:mod:`exoframe._kernels.chain`).

Why: pinocchio's kinematics cost ~1 µs per call here, but an IK solve is a loop of them with compiled
arithmetic in between, and every Python-level call and every array handed to a compiled pass costs
dispatch (~0.5 µs + ~0.16 µs per array). Evaluating the same model's chain inside the compiled loop makes a
whole warm-started solve one call. The chain is read from the pinocchio model (its joint placements, the
joints' motion subspaces, the end-effector frame's placement), so pinocchio stays the model and the
reference: the tests check this pass against ``computeJointJacobians`` / ``updateFramePlacement`` and
against finite differences.

Layout of ``chain`` (4 n + 3, 4), model root frame, n joints:

* rows ``4i .. 4i+2``: joint i's placement in its parent joint's frame at q = 0, ``[R | t]``;
* row ``4i+3``: joint i's rotation axis in its own frame, ``[a, 0]``;
* rows ``4n .. 4n+2``: the end-effector frame's placement in the last joint's frame, ``[R | t]``.

Outputs follow pinocchio's conventions: the end-effector position and rotation in the root frame, and the
joint Jacobians in the WORLD convention of ``data.J`` (column i = [o_i x a_i; a_i], the twist of the point
at the origin), so the compiled Newton iteration and the filter's Jacobian read them unchanged. The passes
that evaluate the chain keep those outputs in one work array, :func:`kinematics_work` (6, n + 4), split by
:func:`~exoframe._kernels.chain.kinematics_views`.
"""

from __future__ import annotations

import functools

import numpy as np

from exoframe._kernels.chain import chain_pose
from exoframe._kernels.common import entry, float64_shaped

#: the joint types this pass evaluates: 1-DoF revolute joints (pinocchio's RX, RY, RZ, RevoluteUnaligned)
REVOLUTE_ANGULAR_TOL = 1e-12


def chain_from_arm(arm) -> np.ndarray | None:
    """The ``chain`` array of ``arm`` (:class:`~exoframe.kinematics.arm_model.ArmModel`), or None if its joints are not
    one serial chain of 1-DoF revolute joints with the end-effector on the last (then use pinocchio)."""
    if not arm.ee_on_serial_chain:
        return None
    return chain_from_model(arm.model, arm.ee_frame_id)


def chain_from_model(model, frame_id: int) -> np.ndarray | None:
    """The ``chain`` array of a pinocchio ``model`` whose joints 1..n are one serial chain of 1-DoF revolute
    joints, ending at frame ``frame_id`` (on the last joint); None if the joints are of another kind.

    The caller checks that the chain is serial and the frame on its last joint (an
    :class:`~exoframe.kinematics.arm_model.ArmModel` does in ``ee_on_serial_chain``)."""
    import pinocchio as pin

    m = model
    d = m.createData()
    pin.forwardKinematics(m, d, pin.neutral(m))
    n = m.njoints - 1
    chain = np.zeros((4 * n + 3, 4))
    for i in range(n):
        s = np.array(d.joints[i + 1].S).reshape(6, -1)
        if s.shape[1] != 1 or np.abs(s[:3, 0]).max() > REVOLUTE_ANGULAR_TOL:
            return None  # not a revolute joint (prismatic, spherical, ...)
        axis = s[3:, 0]
        if abs(np.linalg.norm(axis) - 1.0) > 1e-9:
            return None
        pl = m.jointPlacements[i + 1]
        chain[4 * i:4 * i + 3, :3] = pl.rotation
        chain[4 * i:4 * i + 3, 3] = pl.translation
        chain[4 * i + 3, :3] = axis
    f = m.frames[frame_id].placement
    chain[4 * n:4 * n + 3, :3] = f.rotation
    chain[4 * n:4 * n + 3, 3] = f.translation
    return chain


def chain_in_frame(chain: np.ndarray, frame_pose) -> np.ndarray:
    """A copy of ``chain`` whose root is the fixed frame ``frame_pose`` (pinocchio SE3 of that frame in the
    model's root; e.g. an :class:`~exoframe.kinematics.arm_model.ArmModel`'s ``base_pose``): its kinematics come out
    in that frame. The first joint's placement X_1 becomes frame_pose^-1 X_1."""
    out = chain.copy()
    r_inv = np.asarray(frame_pose.rotation).T
    out[0:3, :3] = r_inv @ chain[0:3, :3]
    out[0:3, 3] = r_inv @ (chain[0:3, 3] - np.asarray(frame_pose.translation))
    return out


def chain_inertials(model) -> np.ndarray:
    """(n, 4): each moving body's centre of mass in its joint's frame (m) and its mass (kg), rows in joint
    order -- what :func:`chain_gravity` needs besides the chain."""
    n = model.njoints - 1
    out = np.zeros((n, 4))
    for i in range(n):
        inertia = model.inertias[i + 1]
        out[i, :3] = inertia.lever
        out[i, 3] = inertia.mass
    return out


def kinematics_work(n: int) -> np.ndarray:
    """The work array (6, n + 4) that holds one chain evaluation (the compiled passes split it into the
    Jacobians, the position and the rotation)."""
    return np.zeros((6, n + 4))




def _chain_joints(chain) -> int:
    """The joint count n of a ``chain`` array (4 n + 3, 4) of float64, else TypeError / ValueError."""
    if not (isinstance(chain, np.ndarray) and chain.dtype == np.float64 and chain.ndim == 2):
        raise TypeError(f"chain must be a 2-D float64 numpy array, got {type(chain).__name__} "
                        f"{getattr(chain, 'dtype', '')} {getattr(chain, 'shape', '')}")
    rows, cols = chain.shape
    if cols != 4 or rows < 7 or (rows - 3) % 4:
        raise ValueError(f"chain must have shape (4 n + 3, 4) with n >= 1 joints, got {chain.shape}")
    return (rows - 3) // 4


class ChainPose:
    """The end-effector pose of a compiled ``chain`` (:func:`chain_from_arm`, :func:`chain_in_frame`) at
    given joint angles: position (3,) m and orientation quaternion (4,) (x, y, z, w; w >= 0) in the chain's
    root frame -- what pinocchio's forward kinematics give for the model it was read from.

    Two ways to call it:

    * ``pose(q_rad, pos_out_m, quat_out_xyzw)`` checks the arrays' dtype and shape on every call;
    * ``update = pose.bind(q_rad, pos_out_m, quat_out_xyzw)`` checks them once and returns a callable of no
      arguments that evaluates the pass on exactly those arrays with no per-call checks and no numba
      dispatcher (about 1 us a call less on a small machine): for a per-tick caller that owns the arrays
      and fills ``q_rad`` in place. The arrays must not be resized or replaced while the callable is used.

    Args:
        chain: the chain array (4 n + 3, 4), float64; kept by reference, so a re-read chain updates in place.

    Attributes:
        chain: that array; ``n``: its number of joints.
    """

    def __init__(self, chain: np.ndarray) -> None:
        self.n = _chain_joints(chain)
        self.chain = chain
        self._kin = kinematics_work(self.n)
        self._pose = entry(chain_pose)  # the arrays are checked in __call__ / bind

    def _check(self, q_rad, pos_out_m, quat_out_xyzw) -> None:
        if not (float64_shaped((self.n,), q_rad) and float64_shaped((3,), pos_out_m)
                and float64_shaped((4,), quat_out_xyzw)):
            raise TypeError(f"ChainPose takes float64 numpy arrays: q_rad ({self.n},), pos_out_m (3,), "
                            f"quat_out_xyzw (4,)")

    def __call__(self, q_rad: np.ndarray, pos_out_m: np.ndarray, quat_out_xyzw: np.ndarray) -> None:
        """Write the pose at ``q_rad`` (n,) rad into ``pos_out_m`` (3,) and ``quat_out_xyzw`` (4,)."""
        self._check(q_rad, pos_out_m, quat_out_xyzw)
        self._pose(self.chain, q_rad, self._kin, pos_out_m, quat_out_xyzw)

    def bind(self, q_rad: np.ndarray, pos_out_m: np.ndarray, quat_out_xyzw: np.ndarray):
        """A callable of no arguments that writes the pose at the current ``q_rad`` into ``pos_out_m`` and
        ``quat_out_xyzw`` (checked here, once; see the class docstring)."""
        self._check(q_rad, pos_out_m, quat_out_xyzw)
        return functools.partial(self._pose, self.chain, q_rad, self._kin, pos_out_m, quat_out_xyzw)
