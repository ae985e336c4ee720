"""The as-built exoskeleton: a seeded perturbation of the nominal model, the way a built arm differs from its CAD.

The nominal model (``exoframe.exo.mass_properties``, the URDF) is what the controller compensates with. A
simulated device (the AIMech motor simulator, ``sim-exo``) integrates an :class:`AsBuiltDevice` instead, so a
wrong mass shows up as residual weight the operator would feel. The perturbation, drawn from ``seed`` with
numpy's PCG64 (any seed gives a device inside these ranges; ``tests/unit/test_as_built.py`` checks it):

- every actuated-arm body (the 7 links and the 2 extension sliders): mass x U(:data:`MASS_SCALE_RANGE`), its
  rotational inertia about the centre of mass scaled alike; centre of mass moved by a vector of uniform random
  direction and length U(0, :data:`COM_OFFSET_MAX_M`);
- unmodelled extras as point masses: a cable loom along the upper arm and one along the forearm
  (:data:`CABLE_KG_RANGE`, at mid-tube), the cuffs' straps and padding (:data:`CUFF_KG_RANGE`, where the
  cuffs sit);
- per joint, Coulomb and viscous friction: the motor model's nominal value (the simulator's
  ``COULOMB`` / ``VISCOUS`` tables) x U(:data:`FRICTION_SCALE_RANGE`). Sources and the reasoning behind
  the ranges: docs/exo_model.md, "The as-built device".

Bodies are named by the full model's joint that carries them (pinocchio attaches a link's inertia to its
parent joint): ``shoulder_flexion`` carries ``link_1``, ..., ``upper_arm_extension`` the upper-arm slider.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exoframe.exo.geometry import JOINT_NAMES
from exoframe.exo.geometry import MOTOR_MODELS as JOINT_MOTORS

#: per-body mass factor range (a built part against its CAD estimate: fasteners, glue, wall thickness)
MASS_SCALE_RANGE = (0.8, 1.25)
#: largest centre-of-mass displacement, m
COM_OFFSET_MAX_M = 0.015
#: a cable loom's mass per segment, kg (CAN + power pair, ~60-150 g/m over ~0.3 m with ties)
CABLE_KG_RANGE = (0.03, 0.08)
#: a cuff's unmodelled straps and padding, kg
CUFF_KG_RANGE = (0.05, 0.15)
#: per-joint friction factor on the motor model's nominal Coulomb and viscous friction
FRICTION_SCALE_RANGE = (0.6, 1.6)
#: the arm bodies the perturbation acts on, by their carrying joint in the full (URDF) model
ARM_BODY_JOINTS = (*JOINT_NAMES[:3], "upper_arm_extension", *JOINT_NAMES[3:5], "forearm_extension",
                   *JOINT_NAMES[5:])
#: where the extras sit, in the carrying joint's frame, m: (joint, point). The cable looms run along the
#: upper-arm and forearm tubes (mid-tube), the upper cuff on the upper-arm tube, the forearm cuff on the elbow
#: output (mass_properties: link_3 "upper-arm CF tube, cuff", link_4 "elbow output, ..., forearm cuff")
CABLE_POINTS = (("shoulder_rotation", (0.02, 0.0, 0.12)), ("wrist_pronation", (0.02, 0.0, 0.08)))
CUFF_POINTS = (("shoulder_rotation", (0.0, 0.04, 0.15)), ("elbow_flexion", (0.0, -0.10, 0.04)))
#: the motor models' nominal friction, N m and N m s/rad (the motor simulator's COULOMB / VISCOUS)
NOMINAL_COULOMB_NM = {"RS03": 0.25, "DM4340": 0.12, "DM4310": 0.03}
NOMINAL_VISCOUS_NM_S = {"RS03": 0.08, "DM4340": 0.04, "DM4310": 0.01}


@dataclass(frozen=True)
class AsBuiltDevice:
    """One simulated device, drawn from ``seed``: the factors and offsets applied to the nominal model.

    Attributes:
        seed: the draw's seed (the profile's ``device.seed``; ``--device-seed`` overrides it).
        mass_scale: (9,) per-body mass factor, order :data:`ARM_BODY_JOINTS`.
        com_offset_m: (9, 3) per-body centre-of-mass displacement, m, in the carrying joint's frame.
        cable_kg: (2,) upper-arm and forearm cable looms, kg. cuff_kg: (2,) upper and forearm cuff extras, kg.
        coulomb_nm: (7,) per-joint Coulomb friction, N m. viscous_nm_s: (7,) viscous friction, N m s/rad.
    """

    seed: int
    mass_scale: np.ndarray
    com_offset_m: np.ndarray
    cable_kg: np.ndarray
    cuff_kg: np.ndarray
    coulomb_nm: np.ndarray
    viscous_nm_s: np.ndarray

    @classmethod
    def from_seed(cls, seed: int) -> "AsBuiltDevice":
        """The device of ``seed`` (a non-negative int)."""
        if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
            raise ValueError(f"device seed {seed!r}: allowed a non-negative integer")
        rng = np.random.default_rng(int(seed))
        n = len(ARM_BODY_JOINTS)
        scale = rng.uniform(*MASS_SCALE_RANGE, n)
        direction = rng.standard_normal((n, 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        offset = direction * rng.uniform(0.0, COM_OFFSET_MAX_M, (n, 1))
        cable = rng.uniform(*CABLE_KG_RANGE, 2)
        cuff = rng.uniform(*CUFF_KG_RANGE, 2)
        c_nom = np.array([NOMINAL_COULOMB_NM[m] for m in JOINT_MOTORS])
        b_nom = np.array([NOMINAL_VISCOUS_NM_S[m] for m in JOINT_MOTORS])
        coulomb = c_nom * rng.uniform(*FRICTION_SCALE_RANGE, 7)
        viscous = b_nom * rng.uniform(*FRICTION_SCALE_RANGE, 7)
        return cls(int(seed), scale, offset, cable, cuff, coulomb, viscous)

    @property
    def device_id(self) -> str:
        """The simulated device's name, as a calibration file records it."""
        return f"aimech-sim/seed-{self.seed}"

    def inertias(self, full_model=None) -> dict:
        """{carrying joint name: pinocchio.Inertia} of the as-built arm bodies, from the nominal ``full_model``
        (default: the URDF's); give it to :class:`~exoframe.exo.model.ExoModel` as ``inertias``."""
        import pinocchio as pin

        if full_model is None:
            from exoframe.exo.model import load_full_model

            full_model = load_full_model()
        out = {}
        for k, name in enumerate(ARM_BODY_JOINTS):
            nom = full_model.inertias[full_model.getJointId(name)]
            s = float(self.mass_scale[k])
            out[name] = pin.Inertia(nom.mass * s, np.array(nom.lever) + self.com_offset_m[k],
                                    np.array(nom.inertia) * s)
        for masses, points in ((self.cable_kg, CABLE_POINTS), (self.cuff_kg, CUFF_POINTS)):
            for m, (name, p) in zip(masses, points):
                out[name] = out[name] + pin.Inertia(float(m), np.array(p, dtype=float), np.zeros((3, 3)))
        return out


def nominal_friction() -> tuple[np.ndarray, np.ndarray]:
    """The nominal model's (Coulomb N m, viscous N m s/rad) per joint (7,), from the motor tables."""
    return (np.array([NOMINAL_COULOMB_NM[m] for m in JOINT_MOTORS]),
            np.array([NOMINAL_VISCOUS_NM_S[m] for m in JOINT_MOTORS]))
