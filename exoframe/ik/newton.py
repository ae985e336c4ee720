"""Damped least-squares Newton-Raphson inverse kinematics on a pinocchio model.

Each iteration takes the end-effector error twist e = log6(T^-1 T*) (in the end-effector frame, so the
LOCAL frame Jacobian maps dq to it; log6's own Jacobian, ~identity near the solution, is left out) and the
damped least-squares step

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
        self._A = np.zeros((r, r))
        self._eye = np.eye(r) * damping * damping
        self._w = np.ones(r)
        if orientation:
            self._w[3:] = rot_weight_m_per_rad
        self._w_col = self._w[:, None].copy()
        self._Jw = np.zeros((r, n))
        import eigenpy

        self._llt = eigenpy.LLT(np.eye(r))  # reused Cholesky of the damped normal matrix
        self._base_identity = bool(np.allclose(arm.base_pose.homogeneous, np.eye(4)))
        self._base_R = arm.base_pose.rotation.copy()
        self._base_p = arm.base_pose.translation.copy()
        self._local = pin.LOCAL
        self._Mt = pin.SE3.Identity()
        #: weighted step only when the cost (m + rot_weight * rad) exceeds this
        self.weight_above = 0.01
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
        q, w = self._q, self._w
        Mt = self._Mt
        if self._base_identity:
            Mt.translation = target_pos_m
            Mt.rotation = target_rot
        else:
            Mt.translation = self._base_R @ target_pos_m + self._base_p
            Mt.rotation = self._base_R @ target_rot
        np.minimum(q_init_rad, hi, out=q)
        np.maximum(q, lo, out=q)
        if not q.dot(q) < math.inf:  # NaN / inf warm start: restart from mid-range
            q[:] = 0.5 * (lo + hi)
        best_cost = math.inf
        best_m = best_rad = math.inf
        reached = False
        orient = self.orientation
        rw = self.rot_weight
        Jw, A, llt, dq, eye = self._Jw, self._A, self._llt, self._dq, self._eye
        it = 0
        while True:
            pin.computeJointJacobians(model, data, q)
            # error in the end-effector frame: iMd = oMf^-1 * target, e = log6(iMd) (twist taking EE to target)
            iMd = pin.updateFramePlacement(model, data, fid).actInv(Mt)
            e = pin.log6(iMd).vector
            t = iMd.translation
            err_m = math.sqrt(t.dot(t))
            err_rad = math.sqrt(e[3] * e[3] + e[4] * e[4] + e[5] * e[5]) if orient else 0.0
            cost = err_m + rw * err_rad
            if cost < best_cost:  # False for NaN, so a NaN iterate is never kept
                best_cost, best_m, best_rad = cost, err_m, err_rad
                self._best[:] = q
            if err_m <= self.tol_m and err_rad <= self.tol_rad:
                reached = True
                break
            if it >= self.max_iter:
                break
            it += 1
            # local-frame Jacobian; log6's own Jacobian is ~identity near the solution (quasi-Newton)
            J = pin.getFrameJacobian(model, data, fid, self._local)
            if not orient:
                Jw[:] = J[:3]
                J = Jw
                e = t  # position only: the local-frame position error, a fresh copy from pinocchio
            elif cost > self.weight_above:
                # far from the target the row weights decide the position/orientation compromise; close to
                # it (the warm-started tracking case) both errors vanish together, so skip the weighting
                np.multiply(J, self._w_col, out=Jw)
                J = Jw
                e *= w
            np.dot(J, J.T, out=A)
            A += eye
            llt.compute(A)
            np.dot(J.T, llt.solve(e), out=dq)
            step = math.sqrt(dq.dot(dq))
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
