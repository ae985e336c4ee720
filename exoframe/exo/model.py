"""The operator's exoskeleton model: pinocchio kinematics and dynamics of the AIMech arm, sized to one person.

Two pinocchio models are built from ``urdf/aimech_exo.urdf``:

- ``full_model``: the URDF as it is, 15 DOF — 6 passive scapular joints, the 7 actuated joints and the two
  prismatic extension joints (``upper_arm_extension``, ``forearm_extension``) whose values are the
  J3-J4 / J4-J5 spacings in metres;
- ``model``: the hot-path model, 7 DOF, the same chain with the passive and extension joints locked
  (``pinocchio.buildReducedModel``). The two extension joints stay live: :meth:`ExoModel.set_arm_lengths_mm`
  rewrites the locked joints' contribution in place (the elbow / wrist joint placements and the merged
  upper-arm / forearm inertias), so changing a person's arm length is setting two joint values, in
  microseconds, with no model rebuild. Passive values given to :meth:`ExoModel.update` move the shoulder's
  placement the same way.

The actuated joints' M, C, G of the locked model are exactly the actuated blocks of the full model's at the
same passive/extension values (the extensions are set, not actuated; the passive joints are measured, not
driven), and its ABA is the forward dynamics of the arm with those joints held.

Frames: exo base frame at the shoulder centre of a right arm, x forward, y left (towards the body), z up;
gravity -z. The arm hangs on the base's z axis at q = 0; abduction moves it to -y. End-effector frame:
``handle`` at the hand (D-H frame 7: x along the hand).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from exoframe._kernels.chain import kinematics_views
from exoframe._kernels.common import entry, float64_shaped
from exoframe._kernels.exo_model import (
    HOME,
    IK_DAMPING2,
    IK_ITERS,
    IK_MAX_STEP,
    IK_PAR_SIZE,
    IK_POSTURE_GAIN,
    IK_TOL,
    Q_MAX,
    Q_MIN,
    handle_state,
    ik_scratch,
    place_extensions,
    position_ik_solve,
)
from exoframe.exo import dh
from exoframe.exo.geometry import FOREARM_RANGE_MM, JOINT_NAMES, UPPER_ARM_RANGE_MM, check_arm_lengths_mm
from exoframe.exo.urdf_builder import (
    FOREARM_EXT_JOINT,
    HANDLE_FRAME,
    Q_MAX_RAD,
    Q_MIN_RAD,
    UPPER_EXT_JOINT,
    URDF_PATH,
    build_urdf,
)
from exoframe.kinematics.chain import chain_from_model, chain_inertials, kinematics_work

_UPPER_LO, _UPPER_HI = UPPER_ARM_RANGE_MM
_FORE_LO, _FORE_HI = FOREARM_RANGE_MM
_Q_SHAPE = (7,)  # the exoskeleton's actuated joints
#: the comfortable posture: upper arm 20 deg forward, slightly abducted, elbow 80 deg, wrist neutral
HOME_Q_RAD = (0.35, 0.15, 0.0, 1.40, 0.0, 0.0, 0.0)


def load_full_model() -> pin.Model:
    """The parametric URDF as a pinocchio model (built from the builder's text if the file is absent)."""
    if URDF_PATH.is_file():
        return pin.buildModelFromUrdf(str(URDF_PATH))
    return pin.buildModelFromXML(build_urdf())


def set_body_inertias(full: pin.Model, inertias: dict) -> None:
    """Replace bodies of the full model: ``inertias`` {carrying joint name: pinocchio.Inertia}; an unknown
    name is a ValueError naming it."""
    for name, inertia in inertias.items():
        jid = full.getJointId(name)
        if jid >= full.njoints:
            raise ValueError(f"no joint {name!r} in the exo model; joints: {', '.join(full.names[1:])}")
        full.inertias[jid] = inertia


class _Extension:
    """One locked prismatic extension in the 7-DOF model: views of the reduced model's child placement,
    body lever and an inertia buffer, and the constants with which
    :func:`~exoframe._kernels.exo_model.place_extensions` applies a length in place."""

    def __init__(self, full: pin.Model, red: pin.Model, joint: str, parent: str, child: str) -> None:
        jf = full.getJointId(joint)
        x_ext = full.jointPlacements[jf]
        if not np.allclose(x_ext.rotation, np.eye(3)) or full.joints[jf].shortname() != "JointModelPZ":
            raise ValueError(f"{joint}: expected a prismatic joint along its parent's z axis")
        jc_full = full.getJointId(child)
        self.q_index = full.joints[jf].idx_q
        jp, jc = red.getJointId(parent), red.getJointId(child)
        self.parent_joint, self.child_joint = jp, jc  # joint ids in the reduced model (1-based)
        # the child's placement is Tz(L) * X: only its z translation depends on L
        self._child_t = red.jointPlacements[jc].translation  # a view into the model
        self._child_z0 = float(x_ext.translation[2] + full.jointPlacements[jc_full].translation[2])
        # merged inertia = parent body + slider moved L along z: mass fixed, COM linear in L, and the
        # rotational inertia about the COM = Ic_parent + Ic_slider + mu * S(delta(L))  (parallel axis)
        ip, isl = full.inertias[full.getJointId(parent)], full.inertias[jf]
        mp, ms = ip.mass, isl.mass
        m = mp + ms
        mu = mp * ms / m
        cp = np.array(ip.lever)
        cs0 = np.array(isl.lever) + x_ext.translation
        ic = np.array(ip.inertia) + np.array(isl.inertia)
        self._inertia = red.inertias[jp]
        self._lever = self._inertia.lever  # a view into the model
        self._buf = np.array(self._inertia.inertia)
        # the parts that do not depend on L, set once
        dx, dy = float(cs0[0] - cp[0]), float(cs0[1] - cp[1])
        self._buf[0, 1] = self._buf[1, 0] = ic[0, 1] - mu * dx * dy
        self._buf[2, 2] = ic[2, 2] + mu * (dx ** 2 + dy ** 2)
        self._lever[0] = (mp * cp[0] + ms * cs0[0]) / m
        self._lever[1] = (mp * cp[1] + ms * cs0[1]) / m
        #: the constants row of :func:`exoframe._kernels.exo_model.place_extensions` (its ``EXT_*`` columns),
        #: which moves the child joint to z0 + L and the merged body's COM and inertia with the slider
        self.k_row = (self._child_z0, float(cs0[2]), float((m - ms) / m), float(cp[2]), float(ms / m), float(mu),
                      float(ic[0, 0] + mu * dy ** 2), float(ic[1, 1] + mu * dx ** 2), float(ic[0, 2]), dx,
                      float(ic[1, 2]), dy)


def _as_vec(x, n: int, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape != (n,):
        raise ValueError(f"{what} has shape {a.shape}; expected ({n},)")
    return a


class ExoModel:
    """pinocchio model of the AIMech 7-DOF arm from urdf/aimech_exo.urdf; the upper-arm and forearm
    extensions are prismatic joints (set, not actuated).

    Per-tick use: :meth:`update` (FK + Jacobian + gravity into preallocated attributes) and
    :meth:`set_arm_lengths_mm`. Both take float64 arrays and allocate nothing of their own.

    Attributes after :meth:`update`:
        ee_pos_m (3,): handle position in the exo base frame, m.
        ee_rot (3, 3): handle orientation.
        ee_quat_xyzw (4,): the same as a unit quaternion, scalar last.
        jac (6, 7): handle Jacobian [linear; angular], LOCAL_WORLD_ALIGNED (base axes, handle origin).
        jac_p (3, 7): view of its linear rows (J_p of eq. 6, 11, 16).
        gravity_nm (7,): G(q) of eq. (1), N m.
    """

    joint_names: tuple[str, ...] = JOINT_NAMES
    passive_joint_names: tuple[str, ...] = dh.PASSIVE_JOINT_NAMES

    def __init__(self, upper_arm_mm: float, forearm_mm: float, inertias: dict | None = None) -> None:
        check_arm_lengths_mm(upper_arm_mm, forearm_mm)
        self.full_model = load_full_model()
        full = self.full_model
        if inertias:  # an as-built or identified arm (exoframe.exo.as_built, exoframe.identification)
            set_body_inertias(full, inertias)
        self._passive_idx = [full.joints[full.getJointId(n)].idx_q for n in dh.PASSIVE_JOINT_NAMES]
        if self._passive_idx != list(range(6)):
            raise RuntimeError(f"passive joints expected first in the URDF chain, got q indices {self._passive_idx}")
        self._passive_slice = slice(0, 6)
        self._act_idx = [full.joints[full.getJointId(n)].idx_q for n in JOINT_NAMES]
        self._locked = [full.getJointId(n) for n in (*dh.PASSIVE_JOINT_NAMES, UPPER_EXT_JOINT, FOREARM_EXT_JOINT)]
        self._q_full_ref = pin.neutral(full)  # passive and extension values of the locked joints
        self._q_full_ref[full.joints[full.getJointId(UPPER_EXT_JOINT)].idx_q] = upper_arm_mm / 1000.0
        self._q_full_ref[full.joints[full.getJointId(FOREARM_EXT_JOINT)].idx_q] = forearm_mm / 1000.0
        self.model = pin.buildReducedModel(full, self._locked, self._q_full_ref)
        if tuple(self.model.names[1:]) != JOINT_NAMES:
            raise RuntimeError(f"URDF actuated joints {tuple(self.model.names[1:])} != {JOINT_NAMES}")
        self._work = self.model.createData()  # pose6, dynamics (update() and the IK use the compiled chain)
        self._full_data = full.createData()
        self.frame_id = self.model.getFrameId(HANDLE_FRAME)
        self._upper = _Extension(full, self.model, UPPER_EXT_JOINT, "shoulder_rotation", "elbow_flexion")
        self._fore = _Extension(full, self.model, FOREARM_EXT_JOINT, "wrist_pronation", "wrist_flexion")
        up, fo = self._upper, self._fore
        self._place = place_extensions
        k = np.array([up.k_row, fo.k_row])  # rows UPPER_ARM, FOREARM; columns EXT_*
        self._place_args = (k, up._child_t, up._lever, up._buf, fo._child_t, fo._lever, fo._buf)
        self._upper_inertia, self._upper_buf = up._inertia, up._buf
        self._fore_inertia, self._fore_buf = fo._inertia, fo._buf
        # shoulder placement = oMi(last passive joint)(passive) * X_J1
        self._last_passive = full.getJointId(dh.PASSIVE_JOINT_NAMES[-1])
        self._x_j1 = full.jointPlacements[full.getJointId(JOINT_NAMES[0])].copy()
        self._j1_placement_index = self.model.getJointId(JOINT_NAMES[0])

        # the joint table the position IK reads (rows HOME, Q_MIN, Q_MAX); the attributes are its rows
        self._ik_joints = np.zeros((3, 7))
        self._ik_joints[HOME], self._ik_joints[Q_MIN], self._ik_joints[Q_MAX] = HOME_Q_RAD, Q_MIN_RAD, Q_MAX_RAD
        self.q_min_rad = self._ik_joints[Q_MIN]
        self.q_max_rad = self._ik_joints[Q_MAX]
        self.home_q_rad = self._ik_joints[HOME]
        # the handle is on the last joint of the chain: every joint moves it
        if self.model.frames[self.frame_id].parentJoint != self.model.njoints - 1:
            raise RuntimeError(f"{HANDLE_FRAME} must hang off the last joint of the exo chain")
        # the per-tick kinematics and G(q) run on the model's chain, compiled (exoframe.kinematics.chain);
        # pinocchio stays the model: the chain is read from it and re-read where a length or passive value
        # moves a joint, and the tests check the pass against pinocchio's own algorithms
        self._chain = chain_from_model(self.model, self.frame_id)
        if self._chain is None:
            raise RuntimeError("the exo's 7 actuated joints must be revolute")
        self._inertial = chain_inertials(self.model)
        self._gravity_vec = np.array(self.model.gravity.linear)
        self._kin = kinematics_work(7)
        self._gwork = np.zeros((7, 9))
        self._handle_state = entry(handle_state)  # update() checks its one outside array itself
        # results of update(): views of the pass's work array, and preallocated arrays
        _, self.ee_pos_m, self.ee_rot = kinematics_views(self._kin, 7)
        self.gravity_nm = np.zeros(7)
        self.ee_quat_xyzw = np.array([0.0, 0.0, 0.0, 1.0])
        self.jac = np.zeros((6, 7))
        self.jac_p = self.jac[:3]
        self.passive = np.zeros(6)
        self._passive_bytes = self.passive.tobytes()
        self.upper_arm_mm = float(upper_arm_mm)
        self.forearm_mm = float(forearm_mm)
        # IK work arrays
        self._ik_q = np.zeros(7)
        self._ik_par = np.zeros(IK_PAR_SIZE)
        self._ik_st = np.zeros(1)
        self._ik_scratch = ik_scratch(7)
        self._ik_kin = kinematics_work(7)
        # the rows of the chain and bodies that a length moves: (chain row of the child joint's z offset,
        # body row of the merged body), per extension
        up, fo = self._upper, self._fore
        self._ext_rows = ((4 * (up.child_joint - 1) + 2, up.parent_joint - 1, up._child_t, up._lever),
                          (4 * (fo.child_joint - 1) + 2, fo.parent_joint - 1, fo._child_t, fo._lever))
        self.set_arm_lengths_mm(upper_arm_mm, forearm_mm)

    # ------------------------------------------------------------------------------------------------
    def set_arm_lengths_mm(self, upper_arm_mm: float, forearm_mm: float) -> None:
        """Set the two prismatic extension joints (J3-J4 and J4-J5 spacing), mm; range-checked first."""
        if not (_UPPER_LO <= upper_arm_mm <= _UPPER_HI and _FORE_LO <= forearm_mm <= _FORE_HI):
            check_arm_lengths_mm(upper_arm_mm, forearm_mm)  # raises with the range named
            raise ValueError(f"arm lengths {upper_arm_mm!r} / {forearm_mm!r} mm are not numbers")
        self._place(upper_arm_mm * 1e-3, forearm_mm * 1e-3, *self._place_args)
        self._upper_inertia.inertia = self._upper_buf
        self._fore_inertia.inertia = self._fore_buf
        chain, inertial = self._chain, self._inertial
        for chain_row, body_row, child_t, lever in self._ext_rows:
            chain[chain_row, 3] = child_t[2]
            inertial[body_row, 2] = lever[2]
        self.upper_arm_mm = upper_arm_mm
        self.forearm_mm = forearm_mm

    def set_passive(self, passive) -> None:
        """Set the passive scapular joints (6,) (m, rad, order ``passive_joint_names``); zero = nominal."""
        p = np.asarray(passive, dtype=float)
        if p.shape != (6,) or not np.all(np.isfinite(p)):
            raise ValueError(f"passive must be 6 finite values {dh.PASSIVE_JOINT_NAMES}; got {p!r}")
        self.passive[:] = p
        self._passive_bytes = self.passive.tobytes()
        self._q_full_ref[self._passive_slice] = self.passive
        pin.forwardKinematics(self.full_model, self._full_data, self._q_full_ref)
        placement = self._full_data.oMi[self._last_passive] * self._x_j1
        self.model.jointPlacements[self._j1_placement_index] = placement
        b = 4 * (self._j1_placement_index - 1)
        self._chain[b:b + 3, :3] = placement.rotation
        self._chain[b:b + 3, 3] = placement.translation

    def update(self, q_rad: np.ndarray, passive: np.ndarray | None = None) -> None:
        """FK, Jacobian and gravity at ``q_rad`` (7,) rad into the preallocated attributes.

        ``passive`` (6,) float64 array: the scapular module's encoder values (zero where the device has
        none); omitted = keep the last values set. The shoulder placement is recomputed only when they change.
        """
        if not float64_shaped(_Q_SHAPE, q_rad):
            raise TypeError(f"q_rad must be a float64 numpy array of shape (7,), got {type(q_rad).__name__} "
                            f"{getattr(q_rad, 'dtype', '')} {getattr(q_rad, 'shape', '')}")
        if passive is not None and passive.tobytes() != self._passive_bytes:  # cheap exact change test
            self.set_passive(passive)
        self._handle_state(self._chain, self._inertial, self._gravity_vec, q_rad, self._kin, self._gwork,
                           self.jac, self.ee_quat_xyzw, self.gravity_nm)

    def pose6(self, q_rad: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The pose vector [x, y, z, roll, pitch, yaw] (m, rad) of eq. (4)'s text; R = Rz(yaw) Ry(pitch) Rx(roll)."""
        if out is None:
            out = np.zeros(6)
        m, d = self.model, self._work
        pin.framesForwardKinematics(m, d, q_rad)
        oMf = d.oMf[self.frame_id]
        out[:3] = oMf.translation
        out[3:] = dh.rpy_from_rotation(oMf.rotation)
        return out

    # --- dynamics of eq. (1): M(q) ddq + C(q, dq) dq + G(q) = tau --------------------------------------
    def mass_matrix(self, q_rad: np.ndarray) -> np.ndarray:
        """M(q) (7, 7), kg m^2, symmetric positive definite."""
        m = pin.crba(self.model, self._work, q_rad)
        return np.triu(m) + np.triu(m, 1).T  # pinocchio fills the upper triangle only

    def coriolis_matrix(self, q_rad: np.ndarray, dq_rad_s: np.ndarray) -> np.ndarray:
        """C(q, dq) (7, 7) with C dq the Coriolis/centrifugal torque and Mdot - 2C skew-symmetric."""
        return np.array(pin.computeCoriolisMatrix(self.model, self._work, q_rad, dq_rad_s))

    def gravity(self, q_rad: np.ndarray) -> np.ndarray:
        """G(q) (7,), N m: the torque that holds the arm still against gravity."""
        return np.array(pin.computeGeneralizedGravity(self.model, self._work, q_rad))

    def forward_dynamics(self, q_rad: np.ndarray, dq_rad_s: np.ndarray, tau_nm: np.ndarray,
                         out: np.ndarray | None = None) -> np.ndarray:
        """Joint accelerations ddq (7,), rad/s^2, from pinocchio's ABA with the passive and extension joints held;
        written into ``out`` when given."""
        ddq = pin.aba(self.model, self._work, q_rad, dq_rad_s, tau_nm)
        if out is None:
            return np.array(ddq)
        np.copyto(out, ddq)
        return out

    # --- inverse kinematics -------------------------------------------------------------------------
    def ik_position(self, target_pos_m: np.ndarray, q_init: np.ndarray, out: np.ndarray, iters: int = 20,
                    tol_m: float = 1e-5, damping: float = 1e-3, posture_gain: float = 0.05,
                    max_step_rad: float = 0.5) -> bool:
        """Damped least-squares position IK with posture regularisation toward ``home_q_rad``.

        Each step: dq = J+ e + (I - J+ J) k (q_home - q), J+ = J^T (J J^T + lambda^2 I)^-1, then clamp to the
        joint limits; a step is capped at ``max_step_rad`` (norm). ``out`` (7,) gets the best joint vector found
        (``q_init`` clamped if nothing better, never NaN). Returns True when the position error fell below ``tol_m``.
        """
        par, st = self._ik_par, self._ik_st
        par[IK_DAMPING2], par[IK_POSTURE_GAIN], par[IK_MAX_STEP], par[IK_TOL] = (damping * damping, posture_gain,
                                                                                max_step_rad, tol_m)
        par[IK_ITERS] = iters
        st[0] = math.inf
        return position_ik_solve(self._chain, target_pos_m, q_init, self._ik_q, self._ik_joints, out, par, st,
                                 self._ik_scratch, self._ik_kin)

    # --- helpers for tools and tests ----------------------------------------------------------------
    def q_full(self, q_rad) -> np.ndarray:
        """The full model's configuration (15,) for actuated ``q_rad`` at the current lengths and passive values."""
        qf = self._q_full_ref.copy()
        qf[self._upper.q_index] = self.upper_arm_mm * 1e-3
        qf[self._fore.q_index] = self.forearm_mm * 1e-3
        qf[self._act_idx] = _as_vec(q_rad, 7, "q_rad")
        return qf

    def check_q(self, q_rad) -> np.ndarray:
        """``q_rad`` as a (7,) float array, or ValueError naming the shape/finite problem (not for the tick)."""
        a = _as_vec(q_rad, 7, "q_rad")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"q_rad has non-finite entries: {a.tolist()}")
        return a
