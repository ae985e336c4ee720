"""The public base of the Cartesian pose mappings: eq. (5) scaling, the latch at engage, the target pose, and
the checks after an IK step. A mapping that solves the IK its own way subclasses :class:`PoseMapping` and
writes one method, :meth:`PoseMapping.solve`.

Every built-in pose mapping has a target of the same shape:

    p* = A p_h + b                 (A = s R_ms; b = the latched offset)
    R* = L R_h Rr                  (orientation mapped), or R* = R_fixed (orientation off)

with the master's handle position p_h and orientation R_h (from its quaternion, normalised on the fly).
The scaled-pose mapping (eq. 5) has

    p_r* = p_r0 + R_ms s (p_h - p_h0),      R_r* = R_ms (R_h R_h0^T) R_ms^T R_r0,

that is L = R_ms, Rr = R_h0^T R_ms^T R_r0, b = p_r0 - s R_ms p_h0: at the instant of :meth:`PoseMapping.reset`
(engage, re-clutch) the target equals the slave's current pose and the slave never jumps. The reference
slave pose is computed from the slave's joints with the mapping's own arm model, so target and IK agree
exactly at engage. Other latches (the workspace mapping's index) override :meth:`PoseMapping.latch_target`.

:class:`PoseTarget` holds A, b, L, Rr, R_fixed and evaluates the target in one compiled call; the passes
themselves are private (``exoframe._kernels.pose_mapping``).
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod

import numpy as np
from pydantic import Field

from exoframe._kernels import pose_mapping as _k
from exoframe._kernels.common import entry, float64_shaped
from exoframe.kinds.base import PluginConfig
from exoframe.kinds.mapping import Mapping, MappingContext, MappingResult, master_to_slave_rpy
from exoframe.kinematics.arm_model import ArmModel
from exoframe.kinematics.rotations import quat_xyzw_to_matrix, rpy_to_matrix

__all__ = ["BaseRotationConfig", "PoseMappingConfig", "PoseMapping", "PoseTarget", "pose_residual",
           "SOLUTION_REACHED", "SOLUTION_NOT_REACHED", "SOLUTION_NONFINITE"]

#: :meth:`PoseMapping.accept_solution` results: tolerance met / not met / not finite (nothing written)
SOLUTION_REACHED, SOLUTION_NOT_REACHED, SOLUTION_NONFINITE = (_k.SOLUTION_REACHED, _k.SOLUTION_NOT_REACHED,
                                                              _k.SOLUTION_NONFINITE)

_V2, _V3, _V4, _M3, _M4 = (2,), (3,), (4,), (3, 3), (4, 4)
_F64 = np.dtype(np.float64)
_INTP = np.dtype(np.intp)

# the passes are called on arrays checked here or owned by the framework: no per-call type resolution
# (see exoframe._kernels.common.entry)
_pose_target = entry(_k.pose_target)
_advance_joint_target = entry(_k.advance_joint_target)
_accept_solution = entry(_k.accept_solution)
_pose_residual = entry(_k.pose_residual)


class BaseRotationConfig(PluginConfig):
    """Settings every pose mapping shares: the position scale and the master-to-slave base rotation."""

    scale: float | None = Field(default=None, gt=0.0, le=10.0,
                                description="position scale s (default: the profile's teleop.scale)")
    master_to_slave_rpy_rad: list[float] | None = Field(
        default=None, min_length=3, max_length=3,
        description="R_ms: master base to slave base, roll-pitch-yaw, rad (default: the profile's "
                    "teleop.master_to_slave_rpy_rad)")


class PoseMappingConfig(BaseRotationConfig):
    """The eq. (5) target: scaled position, and the master's orientation change passed through or not."""

    orientation: bool = Field(default=True, description="pass the master's orientation change through "
                              "(False: keep the slave's orientation at the latched reference)")


class PoseTarget:
    """A, b (3, 3), (3,); L, Rr, R_fixed (3, 3) of the module docstring, and :meth:`evaluate`."""

    __slots__ = ("a", "b", "left", "right", "fixed", "orient", "rot", "_mats")

    def __init__(self, orient: bool) -> None:
        # the five matrices are views of one packed array (one argument for the pass); write them in place
        self._mats = np.zeros((_k.TARGET_ROWS, 3))
        self.a, self.b, self.left, self.right, self.fixed = _k.target_matrices(self._mats)
        for mat in (self.a, self.left, self.right, self.fixed):
            mat[:] = np.eye(3)
        self.orient = bool(orient)
        #: R* of the last evaluation (3, 3)
        self.rot = np.eye(3)

    def evaluate(self, pos_h_m: np.ndarray, quat_h_xyzw: np.ndarray, p_out: np.ndarray,
                 quat_out: np.ndarray, rot_out: np.ndarray | None = None) -> None:
        """The target for the master pose (p_h (3,) m, quaternion (4,)): p* into ``p_out``, R* into
        ``rot_out`` (default :attr:`rot`; any strided (3, 3) view, e.g. of a 4x4 pose) and its quaternion
        into ``quat_out``."""
        rot = self.rot if rot_out is None else rot_out
        if not (float64_shaped(_V3, pos_h_m, p_out) and float64_shaped(_V4, quat_h_xyzw, quat_out)
                and float64_shaped(_M3, rot)):
            raise TypeError("PoseTarget.evaluate takes float64 numpy arrays: positions (3,), quaternions (4,), "
                            "rotation (3, 3)")
        _pose_target(pos_h_m, quat_h_xyzw, self._mats, self.orient, p_out, rot, quat_out)


def pose_residual(t_a: np.ndarray, t_b: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``out`` (2,) = [position distance (m), rotation angle (rad)] between homogeneous poses ``t_a``,
    ``t_b`` (4, 4, float64); returns ``out``."""
    if not (float64_shaped(_M4, t_a, t_b) and float64_shaped(_V2, out)):
        raise TypeError("pose_residual takes float64 numpy arrays: poses (4, 4), out (2,)")
    _pose_residual(t_a, t_b, out)
    return out


class PoseMapping(Mapping, ABC):
    """A Cartesian pose mapping: eq. (5) target from the master's handle pose, then an IK step.

    Built here from the config and context: ``arm`` (the slave's :class:`~exoframe.kinematics.ArmModel`),
    ``scale`` s, ``R_ms``, the latched references ``p_h0``/``R_h0`` (master) and ``p_r0``/``R_r0`` (slave, from
    its joints at engage), the :class:`PoseTarget` ``pose_target``, and ``q_prev_rad``, the last joint target
    (the warm start; the slave's joints at engage). :meth:`map` latches on the first call, evaluates the target
    into ``out.target_pos_m`` / ``out.target_quat_xyzw`` and :attr:`target_rot`, calls :meth:`solve` and times
    both into ``out.solve_us``.

    Args:
        config: a :class:`PoseMappingConfig` (or subclass).
        context: the mapping context (slave, scale, dt_s, profile).
        orient: map the orientation (default: ``config.orientation``).
    """

    Config = PoseMappingConfig

    def __init__(self, config, context: MappingContext, orient: bool | None = None) -> None:
        super().__init__(config, context)
        self.arm = ArmModel.from_slave(context.slave)
        self.scale = float(config.scale if config.scale is not None else context.scale)
        if not self.scale > 0:
            raise ValueError(f"{type(self).__name__}: scale must be > 0, got {self.scale}")
        self.dt_s = float(context.dt_s)
        self._inv_dt = 1.0 / self.dt_s
        self.R_ms = rpy_to_matrix(master_to_slave_rpy(config, context))
        self._R_ms_s = self.R_ms * self.scale
        n = self.arm.n_dof
        self.p_h0 = np.zeros(3)
        self.R_h0 = np.eye(3)
        self.p_r0 = np.zeros(3)
        self.R_r0 = np.eye(3)
        self.q_prev_rad = np.zeros(n)
        self.pose_target = PoseTarget(orient=config.orientation if orient is None else orient)
        self.pose_target.a[:] = self._R_ms_s
        self.pose_target.left[:] = self.R_ms
        #: where :meth:`map` writes R* (3, 3); a subclass may point it at a view (e.g. of its own 4x4 pose)
        self.target_rot = self.pose_target.rot
        #: True once the reference is latched (the first :meth:`map` latches if :meth:`reset` was not called)
        self.latched = False
        #: number of times the reference was latched (engage + re-clutches)
        self.latch_count = 0

    # ------------------------------------------------------------------------------------------------
    def reset(self, sample, slave_state) -> None:
        """Latch master pose (p_h0, R_h0) and slave pose (from the slave's joints) as the reference, then
        :meth:`latch_target`."""
        self.p_h0[:] = sample.ee_pos_m
        quat_xyzw_to_matrix(sample.ee_quat_xyzw, self.R_h0)
        self.q_prev_rad[:] = slave_state.q_rad[:self.arm.n_dof]
        p, R = self.arm.fk(self.q_prev_rad)
        self.p_r0[:] = p
        self.R_r0[:] = R
        self.latch_target(self.pose_target)
        self.latched = True
        self.latch_count += 1

    def latch_target(self, pt: PoseTarget) -> None:
        """Set the latched parts of the target from the references (eq. 5): b = p_r0 - s R_ms p_h0,
        Rr = R_h0^T R_ms^T R_r0, R_fixed = R_r0 (A = s R_ms and L = R_ms are set at construction)."""
        pt.b[:] = self.p_r0 - self._R_ms_s @ self.p_h0
        pt.right[:] = self.R_h0.T @ self.R_ms.T @ self.R_r0
        pt.fixed[:] = self.R_r0

    def target(self, sample, out: MappingResult) -> np.ndarray:
        """The slave target for ``sample``, in the slave base: position and quaternion into
        ``out.target_pos_m`` / ``out.target_quat_xyzw``; returns :attr:`target_rot` (3, 3), written."""
        self.pose_target.evaluate(sample.ee_pos_m, sample.ee_quat_xyzw, out.target_pos_m, out.target_quat_xyzw,
                                  self.target_rot)
        return self.target_rot

    def map(self, sample, slave_state, out: MappingResult) -> None:
        """Fill ``out`` for ``sample``: the target, then :meth:`solve`; latches first if needed."""
        if not self.latched:
            self.reset(sample, slave_state)
        t0 = time.perf_counter()
        rot = self.target(sample, out)
        self.solve(out.target_pos_m, rot, out)
        out.solve_us = (time.perf_counter() - t0) * 1e6

    @abstractmethod
    def solve(self, target_pos_m: np.ndarray, target_rot: np.ndarray, out: MappingResult) -> None:
        """The IK step towards ``target_pos_m`` (3,) m and ``target_rot`` (3, 3), in the slave base: fill
        ``out.q_rad``, ``out.dq_rad_s`` (e.g. with :meth:`advance` or :meth:`accept_solution`), ``out.reached``,
        ``out.residual_m`` and ``out.residual_rad``. Must not allocate beyond the solver's own returns."""

    # helpers for solve() --------------------------------------------------------------------------
    def advance(self, out: MappingResult) -> None:
        """After an IK solve into ``out.q_rad``: ``out.dq_rad_s`` = (q - q_prev) / dt (rad/s), and the warm
        start ``q_prev_rad`` moves on to q."""
        _advance_joint_target(out.q_rad, self.q_prev_rad, self._inv_dt, out.dq_rad_s)

    def accept_solution(self, q_full: np.ndarray, joint_index: np.ndarray, t_ee: np.ndarray,
                        t_target: np.ndarray, tol: np.ndarray, residual: np.ndarray, out: MappingResult) -> int:
        """After a solver's step on its own configuration vector ``q_full`` (float64, 1-D): gather the arm's
        joints ``q_full[joint_index]`` (intp, one per arm joint) into ``out.q_rad`` with their rate (as
        :meth:`advance`), then ``residual`` (2,) = :func:`pose_residual` of the reached end-effector pose
        ``t_ee`` against ``t_target`` (4, 4), judged against ``tol`` (2,) [m, rad].

        Returns :data:`SOLUTION_REACHED` / :data:`SOLUTION_NOT_REACHED`, or :data:`SOLUTION_NONFINITE` when a
        gathered value is not finite or an index is out of range (then nothing is written: keep the previous
        target, ``q_prev_rad``)."""
        if not (isinstance(q_full, np.ndarray) and q_full.dtype is _F64 and q_full.ndim == 1
                and isinstance(joint_index, np.ndarray) and joint_index.dtype == _INTP
                and joint_index.shape == self.q_prev_rad.shape
                and float64_shaped(_M4, t_ee, t_target) and float64_shaped(_V2, tol, residual)):
            raise TypeError("PoseMapping.accept_solution takes float64 numpy arrays q_full (1-D), poses (4, 4), "
                            "tol and residual (2,), and an intp joint_index with one entry per arm joint")
        return _accept_solution(q_full, joint_index, t_ee, t_target, tol, out.q_rad, self.q_prev_rad,
                                self._inv_dt, out.dq_rad_s, residual)
