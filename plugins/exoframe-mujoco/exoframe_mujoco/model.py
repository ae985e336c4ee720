"""The MuJoCo model of one slave arm and its scene: ``pybullet_data``'s URDF compiled by MuJoCo's own URDF
importer, the obstacles of :mod:`exoframe.kinds.scene` added as static boxes.

What the model states beyond the URDF (and why):

- mesh paths: ``package://`` and relative file names resolved against the URDF's folder (pybullet's rule);
- locked joints (the Panda's fingers): welded at their locked position (a fixed joint whose origin is moved
  along the joint axis), so the model's degrees of freedom are exactly the arm's joints;
- fixed links kept as bodies (``fusestatic="false"``): the end-effector frame (``panda_grasptarget``) is a
  body whose pose MuJoCo computes; visual meshes dropped (headless);
- joint damping and armature from :class:`~exoframe_mujoco.robots.RobotSpec`, no Coulomb friction;
- contacts (elliptic cones, ``impratio`` :data:`IMPRATIO`): the arm's geoms touch obstacles only (no
  self-collision, as pybullet's default), with the obstacles' parameters (higher ``priority``): friction from
  the obstacle, ``condim`` 3, a near-rigid ``solref``/``solimp`` (see :class:`ContactModel`); an obstacle with a
  stated stiffness and damping touches through explicit pairs whose normal force is that spring and damper
  (:func:`spring_contact`) and whose friction rows damp slip at MuJoCo's hard-constraint rate
  (:func:`friction_reference`).
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from exoframe.exceptions import ConfigError
from exoframe.kinds.scene import SceneConfig, box_geometry
from exoframe_mujoco.robots import RobotSpec

#: the arm's geoms collide with obstacles (contype 1 & conaffinity 1) but not with each other (conaffinity 0)
ARM_CONTYPE, ARM_CONAFFINITY = 1, 0
OBSTACLE_CONTYPE, OBSTACLE_CONAFFINITY = 0, 1


@dataclass(frozen=True)
class ContactModel:
    """MuJoCo contact parameters of an obstacle surface.

    Attributes:
        timeconst_s: ``solref[0]``, the constraint's time constant, s (MuJoCo: at least twice the timestep
            for a stable contact; smaller is stiffer).
        dampratio: ``solref[1]``, damping ratio (1: critical, no bounce).
        solimp: (d0, dwidth, width_m, midpoint, power): the impedance 0.99 -> 0.999 over 1 mm of penetration
            makes the constraint nearly hard (MuJoCo's default is 0.9 -> 0.95).
    """

    timeconst_s: float
    dampratio: float = 1.0
    solimp: tuple[float, float, float, float, float] = (0.99, 0.999, 0.001, 0.5, 2.0)

    @property
    def solref(self) -> list[float]:
        """MuJoCo's ``solref`` pair for this surface."""
        return [self.timeconst_s, self.dampratio]


#: the impedance ``d`` (``solimp`` dmin = dmax) of a compliant obstacle's contact: MuJoCo's soft contact force is
#: ``f = K r + B v - a / R`` (``R = (1 - d) / d * A_hat``), a spring-damper plus an added mass ``d / (1 - d)``
#: of the contacting body's (0.1 % here; 0.99, the rigid table's, makes it 99 x). A sliding contact's normal
#: force also carries ``D0 mu_f v_t / h`` (``D0 = 1 / R``; MuJoCo's elliptic cone, see
#: :mod:`exoframe_mujoco.surface_law`): at 0.01 that lifted a Panda finger sliding at 0.1 m/s with about 5 N,
#: at 0.001 it is 0.5 N (a 2 kg body sliding at 67 mm/s sits 0.3 % above ``m g / K`` instead of 3 %)
COMPLIANT_IMPEDANCE = 0.001

#: MuJoCo's ``impratio`` (elliptic cones: the friction rows' regulariser is the normal's over it): ``(1 - d) / d``
#: of the compliant impedance gives a compliant contact's friction rows the regulariser of a ``d = 0.5``
#: constraint (``R = A_hat``), so friction holds (no creep below mu F_n) while the normal row is the soft spring
IMPRATIO = (1.0 - COMPLIANT_IMPEDANCE) / COMPLIANT_IMPEDANCE


@dataclass(frozen=True)
class SpringContact:
    """MuJoCo contact parameters that realise a spring of ``K`` N/m and a damper of ``B`` N s/m.

    Attributes:
        solref: ``(-S, -D)``: MuJoCo's direct stiffness and damping (negative ``solref``).
        solimp: ``(d, d, width, 0.5, 2)``: a constant impedance ``d`` (the width does not matter).
    """

    solref: tuple[float, float]
    solimp: tuple[float, float, float, float, float]


def spring_contact(stiffness_n_m: float, damping_n_s_m: float, inv_mass_per_kg: float,
                   impedance: float = COMPLIANT_IMPEDANCE) -> SpringContact:
    """The ``solref``/``solimp`` of an elliptic-cone contact whose normal force is ``K r + B v``.

    MuJoCo (documentation, "Computation: soft constraints" and "solref"): a negative ``solref = (-S, -D)``
    gives the reference acceleration ``aref = -b v - k d r`` with ``b = D / dmax``, ``k = S / dmax^2``; the
    constraint force of a row solves ``(A + R) f = aref - a0`` with the regulariser ``R = (1 - d) / d * A_hat``
    (``A_hat``: MuJoCo's diagonal approximation of the inverse inertia, from ``body_invweight0``). Rewritten,
    ``f = (aref - a1) / R``: at rest (``a1 = 0``) exactly ``-aref / R``, whatever the arm's true inertia. With
    ``dmin = dmax = d`` the normal row (an elliptic cone has one) is

        f = S / ((1 - d) A_hat) r + D / ((1 - d) A_hat) v,   so   S = K (1 - d) A_hat,   D = B (1 - d) A_hat.

    The rest of the force, ``-a1 / R``, is an added mass ``d / (1 - d)`` of ``1 / A_hat``'s: 0.1 % at the default
    ``d``.

    Args:
        stiffness_n_m: the surface's K, N/m (> 0).
        damping_n_s_m: the surface's B, N s/m (>= 0).
        inv_mass_per_kg: ``A_hat`` of the contact's normal, 1/kg: the sum of the two bodies' translational
            ``body_invweight0`` (a static obstacle's is 0).
        impedance: the constant ``d`` in (0, 1).

    Raises:
        ConfigError: a value out of the ranges above.
    """
    if not (stiffness_n_m > 0.0 and damping_n_s_m >= 0.0 and inv_mass_per_kg > 0.0 and 0.0 < impedance < 1.0):
        raise ConfigError(f"mujoco slave: a spring contact needs K > 0 N/m (got {stiffness_n_m}), B >= 0 N s/m "
                          f"(got {damping_n_s_m}), A_hat > 0 1/kg (got {inv_mass_per_kg}) and 0 < d < 1 (got "
                          f"{impedance})")
    scale = (1.0 - impedance) * inv_mass_per_kg
    return SpringContact((-stiffness_n_m * scale, -damping_n_s_m * scale), (impedance, impedance, 0.001, 0.5, 2.0))


def friction_reference(impedance: float, timestep_s: float) -> tuple[float, float]:
    """The ``solreffriction`` of a compliant pair: its friction rows' damping ``b = 1 / h`` (``h``: the timestep).

    Without it the friction rows take the pair's ``solref``: the normal's damping ``b = D / d`` with ``D = B (1 - d)
    A_hat`` (:func:`spring_contact`), 99 B A_hat at ``d = 0.01``, 999 B A_hat at 0.001. MuJoCo's reference
    acceleration is explicit
    (``aref = -b v`` from the step's starting velocity), and ``IMPRATIO`` leaves a friction row the regulariser
    ``R = A_hat``: a sticking contact's slip velocity is multiplied each step by ``1 - h b A / (A + R)``, which
    is below -1 (the slip reverses and grows until the cone clips it) once ``h b`` is above about 4: at
    ``B = 60`` N s/m on the Panda's fingers (``A_hat`` about 0.4 1/kg, h = 1 ms, ``d = 0.01``) ``h b`` is 2.4, at
    790 N s/m 31, and the fingers stuck and slipped every step. ``b = 1 / h`` is MuJoCo's own damping of a hard
    constraint (``solref = (2 h, 1)``, ``d`` near 1: ``b = 2 / (d 2 h)``): the slip is removed in one step, never
    reversed, whatever ``A`` (``h b A / (A + R) < 1``). Friction rows have no position term, so only ``b`` matters.

    Args:
        impedance: the pair's constant ``d`` (``solimp`` dmin = dmax), in (0, 1).
        timestep_s: MuJoCo's timestep ``h``, s (> 0).

    Returns:
        ``(0, -d / h)``: MuJoCo's direct form, ``b = -solreffriction[1] / d``.
    """
    if not (0.0 < impedance < 1.0 and timestep_s > 0.0):
        raise ConfigError(f"mujoco slave: friction rows need 0 < d < 1 (got {impedance}) and a timestep > 0 s "
                          f"(got {timestep_s})")
    return 0.0, -impedance / timestep_s


def _rpy_matrix(rpy) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _floats(text: str | None, default: str) -> list[float]:
    return [float(x) for x in (text or default).split()]


def prepared_urdf(urdf_file: str, spec: RobotSpec) -> tuple[str, ET.Element]:
    """(URDF text MuJoCo can compile, the original parsed root) for ``urdf_file`` with ``spec``'s locks."""
    folder = os.path.dirname(os.path.abspath(urdf_file))
    root = ET.parse(urdf_file).getroot()
    original = ET.parse(urdf_file).getroot()
    joints = {j.get("name"): j for j in root.findall("joint")}
    for name, q0 in spec.locked:
        j = joints.get(name)
        if j is None:
            raise ConfigError(f"mujoco slave: locked joint {name!r} not in {urdf_file}")
        origin = j.find("origin")
        if origin is None:
            origin = ET.SubElement(j, "origin")
        xyz = np.array(_floats(origin.get("xyz"), "0 0 0"))
        axis = np.array(_floats(j.find("axis").get("xyz") if j.find("axis") is not None else None, "1 0 0"))
        if j.get("type") == "prismatic":
            xyz = xyz + _rpy_matrix(_floats(origin.get("rpy"), "0 0 0")) @ (axis * q0)
        elif q0 != 0.0:  # a locked revolute joint would rotate the child frame; none of the arms has one
            raise ConfigError(f"mujoco slave: locking revolute joint {name!r} away from 0 is not supported")
        origin.set("xyz", " ".join(repr(float(v)) for v in xyz))
        j.set("type", "fixed")
        for tag in ("axis", "limit", "dynamics", "safety_controller", "mimic"):
            for el in j.findall(tag):
                j.remove(el)
    for el in list(root):
        if el.tag in ("transmission", "gazebo"):
            root.remove(el)
    for mesh in root.iter("mesh"):
        fn = mesh.get("filename", "")
        fn = fn[len("package://"):] if fn.startswith("package://") else fn
        mesh.set("filename", fn if os.path.isabs(fn) else os.path.join(folder, fn))
    ext = ET.SubElement(root, "mujoco")
    ET.SubElement(ext, "compiler", fusestatic="false", discardvisual="true",
                  balanceinertia="true" if spec.balance_inertia else "false", strippath="false")
    return ET.tostring(root, encoding="unicode"), original


def urdf_limits(root: ET.Element, names: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(lower, upper, velocity, effort) limits of the named URDF joints, from their ``<limit>`` tags."""
    by_name = {j.get("name"): j for j in root.findall("joint")}
    rows = []
    for n in names:
        lim = by_name[n].find("limit")
        rows.append([float(lim.get(k)) for k in ("lower", "upper", "velocity", "effort")])
    a = np.array(rows)
    return a[:, 0].copy(), a[:, 1].copy(), a[:, 2].copy(), a[:, 3].copy()


def _quat_wxyz(R: np.ndarray) -> list[float]:
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).ravel())
    return q.tolist()


def build_spec(urdf_text: str, spec: RobotSpec, timestep_s: float, integrator: str, gravity_m_s2: float):
    """The arm's ``MjSpec``: URDF compiled with the stated joint dynamics and contact filter, no obstacles."""
    import mujoco

    ms = mujoco.MjSpec.from_string(urdf_text)
    ms.option.timestep = timestep_s
    ms.option.integrator = {"implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
                            "euler": mujoco.mjtIntegrator.mjINT_EULER}[integrator]
    ms.option.gravity = [0.0, 0.0, -gravity_m_s2]
    # elliptic friction cones: one normal row per contact (spring_contact's mapping), friction rows stiffened
    # by impratio
    ms.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    ms.option.impratio = IMPRATIO
    arm = [j for j in ms.joints]
    if len(arm) != len(spec.ready_rad):
        raise ConfigError(f"mujoco slave: {len(arm)} movable joints in the model, the robot table has "
                          f"{len(spec.ready_rad)}")
    for j, damping, armature in zip(arm, spec.damping_nm_s_rad, spec.armature_kg_m2):
        j.damping = [damping, 0.0, 0.0]  # MuJoCo 4: (linear, higher-order terms) of the damping law
        j.armature = armature
        j.frictionloss = 0.0
    for i, g in enumerate(ms.geoms):
        g.contype, g.conaffinity, g.condim = ARM_CONTYPE, ARM_CONAFFINITY, 3
        if not g.name:  # explicit contact pairs (compliant obstacles) name their geoms
            g.name = f"arm_geom_{i}"
    return ms


def arm_inverse_masses(m) -> dict[str, float]:
    """MuJoCo's ``A_hat`` of each colliding arm geom's body (translational ``body_invweight0``, 1/kg) in the
    compiled arm model ``m``: the figure MuJoCo's contact regulariser uses (:func:`spring_contact`). Geoms of
    bodies welded to the world (the base link: ``A_hat`` 0) are left out: they cannot press on anything."""
    return {m.geom(g).name: float(m.body_invweight0[m.geom_bodyid[g], 0]) for g in range(m.ngeom)
            if m.geom_contype[g] and m.body_invweight0[m.geom_bodyid[g], 0] > 0.0}


def add_obstacles(ms, scene: SceneConfig, world_R_base: np.ndarray, world_p_base: np.ndarray,
                  contact: ContactModel, arm_inverse_mass: dict[str, float]) -> list[str]:
    """Add ``scene``'s obstacles as static boxes on the world body; returns their geom names.

    An obstacle with ``contact_stiffness_n_m`` (N/m) and ``contact_damping_n_s_m`` (N s/m) touches the arm
    through one explicit contact pair per arm geom (``arm_inverse_mass``: :func:`arm_inverse_masses`) with
    :func:`spring_contact`'s parameters, so its normal force is ``K r + B v`` whichever link touches it; the
    others collide by ``contype``/``conaffinity`` with the near-rigid ``contact``.
    """
    import mujoco

    names = []
    for k, ob in enumerate(scene.all_obstacles()):
        centre, half, rpy = box_geometry(ob)
        pos = world_R_base @ np.asarray(centre) + world_p_base
        R = world_R_base @ _rpy_matrix(rpy)
        g = ms.worldbody.add_geom()
        g.name = f"obstacle_{k}_{ob.kind}"
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.size = list(half)
        g.pos = pos.tolist()
        g.quat = _quat_wxyz(R)
        g.contype, g.conaffinity, g.condim, g.priority = OBSTACLE_CONTYPE, OBSTACLE_CONAFFINITY, 3, 1
        friction = [ob.lateral_friction, 0.005, 0.0001]
        g.friction = friction
        g.solref = contact.solref
        g.solimp = list(contact.solimp)
        g.rgba = [0.6, 0.6, 0.7, 1.0]
        if ob.contact_stiffness_n_m is not None:
            g.conaffinity = 0  # its contacts are the explicit pairs only (no duplicates from the filter)
            for arm_geom, inv_mass in arm_inverse_mass.items():
                spring = spring_contact(ob.contact_stiffness_n_m, ob.contact_damping_n_s_m or 0.0, inv_mass)
                pair = ms.add_pair()
                pair.geomname1, pair.geomname2 = g.name, arm_geom
                pair.condim = 3
                pair.friction = [friction[0], friction[0], friction[1], friction[2], friction[2]]
                pair.solref = list(spring.solref)
                pair.solimp = list(spring.solimp)
                pair.solreffriction = list(friction_reference(spring.solimp[0], ms.option.timestep))
        names.append(g.name)
    return names
