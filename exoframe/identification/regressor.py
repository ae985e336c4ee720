"""The static joint-torque regressor of the exo arm: tau_static(q) = Y(q) theta (eq. 1 at dq = ddq = 0, so tau = G).

pinocchio's ``computeJointTorqueRegressor(model, data, q, 0, 0)`` gives, for every body, ten columns in the
order of ``Inertia.toDynamicParameters``: [m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]
(first moments and inertia about the carrying joint's origin, in its frame). At zero velocity and acceleration
only the first four of each body can be non-zero (gravity acts on mass and centre of mass only), so the
parameter vector here is 4 per arm body (:data:`~exoframe.exo.as_built.ARM_BODY_JOINTS`, 9 bodies, 36
parameters) and the rows are the 7 actuated joints. The full (URDF) model is used, at the arm lengths and
passive values of the :class:`~exoframe.exo.model.ExoModel` given, so the sliders are bodies of their own.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from exoframe.exo.as_built import ARM_BODY_JOINTS

#: the parameters of each body the static regressor sees
BODY_PARAMS = ("m", "mcx", "mcy", "mcz")
N_PARAMS = 4 * len(ARM_BODY_JOINTS)


def parameter_names() -> list[str]:
    """``<joint>.<param>`` for every entry of the parameter vector (kg, kg m)."""
    return [f"{j}.{p}" for j in ARM_BODY_JOINTS for p in BODY_PARAMS]


class StaticRegressor:
    """Y(q) (7, :data:`N_PARAMS`) of the exo at its current arm lengths; the kinematics only (any inertias)."""

    def __init__(self, exo) -> None:
        self.exo = exo
        self.model = exo.full_model
        self.data = self.model.createData()
        m = self.model
        self.rows = [m.joints[m.getJointId(n)].idx_v for n in exo.joint_names]
        cols = []
        for name in ARM_BODY_JOINTS:
            j = m.getJointId(name)
            cols.extend(range(10 * (j - 1), 10 * (j - 1) + 4))
        self.cols = np.array(cols)
        self._zero = np.zeros(m.nv)

    def at(self, q_rad) -> np.ndarray:
        """Y(q) (7, 36) at the actuated joint angles ``q_rad`` (7,), N m per (kg | kg m)."""
        y = pin.computeJointTorqueRegressor(self.model, self.data, self.exo.q_full(q_rad), self._zero, self._zero)
        return np.array(y[np.ix_(self.rows, self.cols)])

    def stack(self, qs) -> np.ndarray:
        """The stacked regressor (7 N, 36) of N poses ``qs`` (N, 7)."""
        return np.vstack([self.at(q) for q in np.asarray(qs, dtype=float)])


def parameters_of(full_model) -> np.ndarray:
    """The parameter vector (36,) of ``full_model``'s arm bodies: [m, m c] per body (kg, kg m)."""
    out = []
    for name in ARM_BODY_JOINTS:
        out.extend(full_model.inertias[full_model.getJointId(name)].toDynamicParameters()[:4])
    return np.array(out)


def inertias_from_parameters(theta, nominal_full_model) -> dict:
    """{joint: pinocchio.Inertia} with mass and centre of mass from ``theta`` (36,); the rotational inertia
    about the centre of mass (which the static terms cannot see) is the nominal one scaled with the mass.
    A body whose mass comes out not positive is a ValueError naming it."""
    theta = np.asarray(theta, dtype=float)
    out = {}
    for k, name in enumerate(ARM_BODY_JOINTS):
        m, mc = float(theta[4 * k]), theta[4 * k + 1: 4 * k + 4]
        if not m > 1e-6:
            raise ValueError(f"body on {name}: identified mass {m:.4g} kg is not positive")
        nom = nominal_full_model.inertias[nominal_full_model.getJointId(name)]
        out[name] = pin.Inertia(m, mc / m, np.array(nom.inertia) * (m / nom.mass))
    return out
