"""Damped least-squares Newton-Raphson inverse kinematics on a pinocchio model.

Each iteration linearises the end-effector pose error e = [p* - p, log3(R* R^T)] (world-aligned, so
the frame Jacobian in LOCAL_WORLD_ALIGNED maps dq to it) and takes the damped least-squares step

    dq = J^T (J J^T + lambda^2 I)^-1 W e

clipped to a maximum step norm and then projected onto the joint limits. Warm-started from the previous
tick's solution, a tracking target converges in one or two iterations. An unreachable target ends at the
iteration cap with the best iterate found and ``reached = False``; the output is never NaN.
"""

from __future__ import annotations

import math

import numpy as np

from exoframe.ik.arm_model import ArmModel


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
    """

    def __init__(self, arm: ArmModel, orientation: bool = True, damping: float = 1e-3, tol_m: float = 1e-5,
                 tol_rad: float = 1e-4, max_iter: int = 20, max_step_rad: float = 0.3,
                 rot_weight_m_per_rad: float = 0.2) -> None:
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
        r = 6 if orientation else 3
        self._rows = r
        self._q = np.zeros(n)
        self._best = np.zeros(n)
        self._dq = np.zeros(n)
        self._e = np.zeros(r)
        self._A = np.zeros((r, r))
        self._eye = np.eye(r) * damping * damping
        self._w = np.ones(r)
        if orientation:
            self._w[3:] = rot_weight_m_per_rad
        self._w_col = self._w[:, None].copy()
        self._Jw = np.zeros((r, n))
        import eigenpy

        self._llt = eigenpy.LLT(np.eye(r))  # reused Cholesky of the damped normal matrix
        self._p_w = np.zeros(3)
        self._R_w = np.eye(3)
        self._R_err = np.zeros((3, 3))
        self._base_identity = bool(np.allclose(arm.base_pose.homogeneous, np.eye(4)))
        self._base_R = arm.base_pose.rotation.copy()
        self._base_p = arm.base_pose.translation.copy()
        self._lws = pin.LOCAL_WORLD_ALIGNED
        #: results of the last solve
        self.reached = False
        self.residual_m = 0.0
        self.residual_rad = 0.0
        self.iterations = 0

    def solve(self, target_pos_m: np.ndarray, target_rot: np.ndarray, q_init_rad: np.ndarray,
              q_out_rad: np.ndarray) -> bool:
        """Solve for the base-frame target (position (3,) m, rotation (3, 3)) from ``q_init_rad``.

        Writes the solution (or the best iterate) into ``q_out_rad`` and returns ``reached``; the residuals
        are left in :attr:`residual_m` / :attr:`residual_rad` and the count in :attr:`iterations`.
        """
        pin, model, data, fid = self._pin, self.arm.model, self.arm.data, self.arm.ee_frame_id
        lo, hi = self.arm.q_min_rad, self.arm.q_max_rad
        q, e, w = self._q, self._e, self._w
        if self._base_identity:
            p_w, R_w = target_pos_m, target_rot
        else:
            p_w, R_w = self._p_w, self._R_w
            np.dot(self._base_R, target_pos_m, out=p_w)
            p_w += self._base_p
            np.dot(self._base_R, target_rot, out=R_w)
        np.minimum(q_init_rad, hi, out=q)
        np.maximum(q, lo, out=q)
        if not np.isfinite(q).all():
            q[:] = 0.5 * (lo + hi)
        best_cost = math.inf
        best_m = best_rad = math.inf
        reached = False
        orient = self.orientation
        Jw, A, llt, dq = self._Jw, self._A, self._llt, self._dq
        px, py, pz = float(p_w[0]), float(p_w[1]), float(p_w[2])
        it = 0
        while True:
            pin.computeJointJacobians(model, data, q)
            oMf = pin.updateFramePlacement(model, data, fid)
            t = oMf.translation
            ex, ey, ez = px - t[0], py - t[1], pz - t[2]
            e[0], e[1], e[2] = ex, ey, ez
            err_m = math.sqrt(ex * ex + ey * ey + ez * ez)
            if orient:
                np.dot(R_w, oMf.rotation.T, out=self._R_err)
                e[3:] = pin.log3(self._R_err)
                err_rad = math.sqrt(float(e[3:].dot(e[3:])))
            else:
                err_rad = 0.0
            cost = err_m + self.rot_weight * err_rad
            if cost < best_cost:  # False for NaN, so a NaN iterate is never kept
                best_cost, best_m, best_rad = cost, err_m, err_rad
                self._best[:] = q
            if err_m <= self.tol_m and err_rad <= self.tol_rad:
                reached = True
                break
            if it >= self.max_iter:
                break
            it += 1
            J = pin.getFrameJacobian(model, data, fid, self._lws)
            if orient:
                np.multiply(J, self._w_col, out=Jw)
                e *= w
            else:
                Jw[:] = J[:3]
            np.dot(Jw, Jw.T, out=A)
            A += self._eye
            llt.compute(A)
            np.dot(Jw.T, llt.solve(e), out=dq)
            step = math.sqrt(float(dq.dot(dq)))
            if not step < math.inf:  # NaN or inf: stop with the best iterate
                break
            if step > self.max_step_rad:
                dq *= self.max_step_rad / step
            q += dq
            np.minimum(q, hi, out=q)
            np.maximum(q, lo, out=q)
        q_out_rad[:] = self._best
        self.reached = reached
        self.residual_m = best_m
        self.residual_rad = best_rad
        self.iterations = it
        return reached
