"""Damped least-squares Newton-Raphson inverse kinematics on a pinocchio model.

Each iteration takes the end-effector error e = [p* - p; log3(R* R^T)] in the base frame (the
LOCAL_WORLD_ALIGNED Jacobian maps dq to it; log3's own Jacobian, ~identity near the solution, is left out)
and the damped least-squares step

    dq = J^T (J J^T + lambda^2 I)^-1 W e

clipped to a maximum step norm and then projected onto the joint limits. Warm-started from the previous
tick's solution, a tracking target converges in one or two iterations. An unreachable target ends at the
iteration cap with the best iterate found and ``reached = False``; for a finite target the output is never
NaN. A non-finite target (no iterate has a finite cost) gives ``reached = False``, NaN joints and infinite
residuals: a failed result the caller must refuse, never the initial or an earlier solution. The arithmetic of
an iteration is compiled (:func:`exoframe._kernels.newton.newton_step`); for a chain of revolute joints the whole
solve is one compiled call on the chain read from the pinocchio model (:mod:`exoframe.kinematics.chain`),
otherwise pinocchio computes the kinematics between compiled iterations.
"""

from __future__ import annotations

import numpy as np

from exoframe._kernels.common import entry, float64_shaped
from exoframe._kernels.newton import (
    BEST_M,
    BEST_RAD,
    DAMPING2,
    ITERATIONS,
    MAX_ITER,
    MAX_STEP,
    ORIENTATION,
    PAR_SIZE,
    Q_BEST,
    Q_MAX,
    Q_MIN,
    REACHED,
    ROT_WEIGHT,
    ST_SIZE,
    STEPPED,
    TOL_M,
    TOL_RAD,
    WEIGHT_ABOVE,
    Q,
    newton_scratch,
    newton_solve_chain,
    newton_step,
    warm_start,
)
from exoframe.kinematics.arm_model import ArmModel
from exoframe.kinematics.chain import chain_from_arm, kinematics_work

_V3, _M3 = (3,), (3, 3)  # target position and rotation shapes


class DampedNewtonIK:
    """Damped Newton-Raphson IK for one arm. ``solve`` allocates nothing beyond pinocchio's return values.

    Args:
        arm: the reduced model of the slave chain.
        orientation: solve for orientation as well as position (False: position only, 3 rows).
        damping: lambda of the damped least-squares step (units of the error: m / rad).
        tol_m, tol_rad: convergence tolerances on position and orientation error.
        max_iter: iteration cap per solve.
        max_step_rad: largest joint step norm per iteration, rad.
        rot_weight_m_per_rad: weight of orientation rows relative to position rows, m/rad.
        weight_above: the cost (m + rot_weight * rad) above which the rows are weighted; below it both
            errors vanish together and the plain step is taken.
        compiled_chain: evaluate the kinematics inside one compiled solve
            (:mod:`exoframe.kinematics.chain`, read from the same pinocchio model) when the arm is a chain
            of revolute joints; False, or any other arm, calls pinocchio between compiled iterations.
    """

    def __init__(self, arm: ArmModel, orientation: bool = True, damping: float = 1e-3, tol_m: float = 1e-5,
                 tol_rad: float = 1e-4, max_iter: int = 20, max_step_rad: float = 0.3,
                 rot_weight_m_per_rad: float = 0.2, weight_above: float = 0.01, compiled_chain: bool = True) -> None:
        import pinocchio as pin

        if max_iter < 1:
            raise ValueError(f"max_iter must be >= 1, got {max_iter}")
        if not (damping >= 0 and tol_m > 0 and tol_rad > 0 and max_step_rad > 0 and rot_weight_m_per_rad > 0):
            raise ValueError("damping >= 0 and tol_m, tol_rad, max_step_rad, rot_weight_m_per_rad > 0 required")
        self._pin = pin
        self.arm = arm
        self.orientation = orientation
        self.damping = damping
        self.tol_m = tol_m
        self.tol_rad = tol_rad
        self.max_iter = max_iter
        self.max_step_rad = max_step_rad
        self.rot_weight = rot_weight_m_per_rad
        n = arm.n_dof
        self._shape = (n,)
        # the limits (read once, here), the iterate and the best iterate, as the compiled pass's joint table
        self._joints = np.zeros((4, n))
        self._joints[Q_MIN], self._joints[Q_MAX] = arm.q_min_rad, arm.q_max_rad
        self._q, self._best = self._joints[Q], self._joints[Q_BEST]
        self._base_identity = bool(np.allclose(arm.base_pose.homogeneous, np.eye(4)))
        self._base_R = arm.base_pose.rotation.copy()
        self._base_p = arm.base_pose.translation.copy()
        self._p_t = np.zeros(3)
        self._rot_t = np.zeros((3, 3))
        self.weight_above = weight_above
        # the compiled iteration reads pinocchio's data.J and the end-effector placement in place
        if not arm.ee_on_serial_chain:
            raise ValueError("DampedNewtonIK needs a serial chain of 1-DoF joints with the end-effector "
                             "on its last joint")
        self._step = newton_step
        self._j_world = arm.data.J
        placement = arm.data.oMf[arm.ee_frame_id]
        self._p, self._rot = placement.translation, placement.rotation
        self._par = np.zeros(PAR_SIZE)
        par = self._par
        par[DAMPING2], par[MAX_STEP], par[ROT_WEIGHT], par[WEIGHT_ABOVE] = (damping * damping, max_step_rad,
                                                                          rot_weight_m_per_rad, self.weight_above)
        par[TOL_M], par[TOL_RAD], par[ORIENTATION], par[MAX_ITER] = tol_m, tol_rad, float(orientation), max_iter
        self._st = np.zeros(ST_SIZE)
        self._chain = chain_from_arm(arm) if compiled_chain else None
        self._solve_chain = entry(newton_solve_chain)  # solve() checks the arrays it is given
        self._kin = kinematics_work(n)
        self._scratch = newton_scratch(n)
        #: results of the last solve
        self.reached = False
        self.residual_m = 0.0
        self.residual_rad = 0.0
        self.iterations = 0

    def solve(self, target_pos_m: np.ndarray, target_rot: np.ndarray, q_init_rad: np.ndarray,
              q_out_rad: np.ndarray) -> bool:
        """Solve for the base-frame target (position (3,) m, rotation (3, 3)) from ``q_init_rad``.

        Writes the solution (or the best iterate) into ``q_out_rad`` and returns ``reached``; the residuals
        are left in :attr:`residual_m` / :attr:`residual_rad` and the count in :attr:`iterations`. A target
        with a NaN or inf entry writes NaN joints and leaves infinite residuals (``reached`` False).
        """
        pin, model, data = self._pin, self.arm.model, self.arm.data
        fid, joints, q = self.arm.ee_frame_id, self._joints, self._q
        if self._base_identity:
            p_t, rot_t = target_pos_m, target_rot
        else:  # into the model's root frame
            p_t, rot_t = self._p_t, self._rot_t
            np.dot(self._base_R, target_pos_m, out=p_t)
            p_t += self._base_p
            np.dot(self._base_R, target_rot, out=rot_t)
        st, par = self._st, self._par
        if self._chain is not None:  # the whole solve in one compiled call
            if not (float64_shaped(_V3, p_t) and float64_shaped(_M3, rot_t)
                    and float64_shaped(self._shape, q_init_rad)):
                raise TypeError(f"DampedNewtonIK.solve takes float64 numpy arrays: target_pos_m (3,), target_rot "
                                f"(3, 3), q_init_rad {self._shape}")
            code = self._solve_chain(self._chain, p_t, rot_t, q_init_rad, joints, par, st, self._kin, self._scratch)
            it = int(st[ITERATIONS])
        else:
            warm_start(q_init_rad, joints, st)  # clipped; a NaN / inf warm start restarts from mid-range
            step, p, rot, jw = self._step, self._p, self._rot, self._j_world
            scratch, cap = self._scratch, self.max_iter
            it = 0
            while True:
                pin.computeJointJacobians(model, data, q)
                pin.updateFramePlacement(model, data, fid)  # p, rot are views of this placement
                code = step(jw, p, rot, p_t, rot_t, joints, par, st, scratch, it < cap)
                if code != STEPPED:
                    break
                it += 1
        reached = code == REACHED
        q_out_rad[:] = self._best
        self.reached = reached
        self.residual_m = st[BEST_M]
        self.residual_rad = st[BEST_RAD]
        self.iterations = it
        return reached
