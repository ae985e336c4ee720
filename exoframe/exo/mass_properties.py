"""Masses, centres of mass and inertias of the AIMech arm's bodies (numbers and sources: urdf/README.md).

Each body is one URDF link. Motors use their datasheet masses; structure (carbon-fibre tubes, aluminium
brackets, cuffs) is estimated from its dimensions. Every body's inertia is that of a solid cylinder of the
body's mass with the listed radius and length, centred at the COM, a deliberate simplification: gravity
compensation depends only on mass and COM, and the cylinder keeps the inertia physically consistent
(positive definite, triangle inequality) for the dynamics.

Frames: ``link_k`` (k = 1..7) is D-H frame k-1 rotated by ``theta_k`` (its z axis is joint k's axis);
``upper_arm_slider`` is ``link_3`` moved d_3 along z (it sits at the elbow); ``forearm_slider`` is
``link_5`` moved d_5 along z (it sits at the wrist).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: motor masses, kg (vendor datasheets; see urdf/README.md)
RS03_KG = 0.88
DM4340_KG = 0.362
DM4310_KG = 0.30


@dataclass(frozen=True)
class Body:
    """One rigid body: mass (kg), COM (m) in the link frame, and the cylinder its inertia is taken from."""

    link: str
    mass_kg: float
    com_m: tuple[float, float, float]
    radius_m: float
    length_m: float
    axis: str  # cylinder axis in the link frame: "x", "y" or "z"
    note: str = ""

    def inertia_kg_m2(self) -> np.ndarray:
        """3x3 inertia about the COM, in the link frame's axes (solid cylinder)."""
        m, r, h = self.mass_kg, self.radius_m, self.length_m
        axial = 0.5 * m * r * r
        transverse = m * (3 * r * r + h * h) / 12.0
        i = {"x": 0, "y": 1, "z": 2}[self.axis]
        diag = [transverse] * 3
        diag[i] = axial
        return np.diag(diag)


#: the passive scapular module's moving parts (trunk to shoulder); they carry the whole arm but their own
#: masses never enter the actuated joints' dynamics (they are upstream of joint 1)
PASSIVE_BODIES = (
    Body("scapula_carriage", 0.40, (0.0, 0.08, 0.0), 0.02, 0.16, "y", "linear-guide carriage, Al"),
    Body("scapula_link_a", 0.15, (0.0, -0.05, 0.0), 0.015, 0.10, "y", "dual-plane linkage, Al"),
    Body("scapula_link_b", 0.15, (0.0, -0.05, 0.0), 0.015, 0.10, "y", "dual-plane linkage, Al"),
    Body("scapula_link_c", 0.20, (0.0, -0.08, 0.0), 0.015, 0.16, "y", "linkage arm to the ball joint, Al"),
    Body("scapula_ball_a", 0.05, (0.0, 0.0, 0.0), 0.02, 0.03, "x", "ball-joint cage"),
    Body("scapula_ball_b", 0.05, (0.0, 0.0, 0.0), 0.02, 0.03, "y", "ball-joint cage"),
)
#: fixed below the ball joint; D-H frame 0's origin (the shoulder centre)
SHOULDER_BASE_BODY = Body("shoulder_base", RS03_KG + 0.30, (0.0, 0.0, 0.03), 0.05, 0.07, "z",
                          "J1 RS03 + shoulder mount bracket, Al")


#: the actuated arm, shoulder to hand
ARM_BODIES = (
    Body("link_1", RS03_KG + 0.22, (0.02, 0.0, 0.06), 0.05, 0.07, "z", "J2 RS03 + Al bracket"),
    Body("link_2", RS03_KG + 0.22, (0.0, -0.06, 0.0), 0.05, 0.07, "y", "J3 RS03 + humeral ring, Al"),
    Body("link_3", 0.35, (0.0, 0.0, 0.12), 0.03, 0.24, "z", "upper-arm CF tube, cuff, rheostat"),
    Body("upper_arm_slider", DM4340_KG + 0.24, (0.0, 0.0, -0.02), 0.04, 0.08, "z",
         "sliding rail + J4 DM4340 at the elbow"),
    Body("link_4", DM4310_KG + 0.25, (0.0, -0.06, 0.0), 0.04, 0.12, "y", "elbow output, J5 DM4310, forearm cuff"),
    Body("link_5", 0.15, (0.0, 0.0, 0.08), 0.035, 0.16, "z", "pronation ring + forearm CF tube, rheostat"),
    Body("forearm_slider", DM4310_KG + 0.15, (0.0, 0.0, -0.02), 0.035, 0.07, "z",
         "sliding rail + J6 DM4310 at the wrist"),
    Body("link_6", DM4310_KG + 0.06, (0.03, 0.0, 0.0), 0.035, 0.05, "z", "J7 DM4310 + bracket"),
    Body("link_7", 0.15, (0.05, 0.0, 0.0), 0.02, 0.10, "x", "handle"),
)


def arm_mass_kg() -> float:
    """Total mass carried by the shoulder joints, kg."""
    return sum(b.mass_kg for b in ARM_BODIES)
