"""The arms this plugin can simulate, all from ``pybullet_data``: URDF file, frames and start posture."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from exoframe.exceptions import ConfigError


@dataclass(frozen=True)
class RobotSpec:
    """What the slave needs to know about one arm beyond its URDF.

    Attributes:
        urdf: path relative to ``pybullet_data``.
        base_frame: URDF link the base frame is attached to.
        ee_frame: URDF link used as the end-effector (tool centre point).
        ready_rad: start posture of the arm joints, rad (same order as the URDF's revolute joints).
        locked: positions of non-arm movable joints (e.g. fingers), by joint name; held fixed.
        ddq_max: joint acceleration limits, rad/s^2; dddq_max: joint jerk limits, rad/s^3 (the real
            robot's datasheet where there is one: URDFs carry neither).
        armature_kg_m2: the motors' reflected rotor inertia per arm joint, kg m^2, added to its link's inertia
            (pybullet has no armature: as an isotropic inertia of that size, so it adds at least that about the
            joint axis); empty: none added. See :data:`ROBOTS`.
    """

    urdf: str
    base_frame: str
    ee_frame: str
    ready_rad: tuple[float, ...]
    locked: tuple[tuple[str, float], ...] = ()
    ddq_max: tuple[float, ...] = ()
    dddq_max: tuple[float, ...] = ()
    armature_kg_m2: tuple[float, ...] = ()


#: Armature. pybullet integrates an applied torque explicitly (the step's velocity change comes from the torque
#: computed at its start), so a velocity feedback of gain D on a joint inertia I is stable only for D h / I < 2
#: (h: the physics step). The impedance mode's damping is D = 2 sqrt(K) on the task (10 N m/rad: 6.3 N m s/rad)
#: and 2 sqrt(k_ns) in the null space (20 N m/rad: 8.9): at h = 2 ms that needs I above ~0.01 kg m^2 at every
#: joint. pybullet_data's Panda URDF gives every link an isotropic 0.1 kg m^2 (of the order of a Panda joint's
#: reflected rotor inertia, MuJoCo Menagerie's armature 0.1), so it adds none and keeps its dynamics. The KUKA's
#: and the xArm's URDFs carry only the links' own inertias (KUKA flange link 7: 0.001 kg m^2, xArm link6: 8e-5),
#: and without their motors' inertia their impedance mode chattered at the torque-rate limit (KUKA: 0.38 rad off
#: a 0.05 rad move; xArm: a joint past its limit): they get the MuJoCo plugin's armature figures (its
#: ``robots.py``: no public figure for either, the Panda's order), so both engines simulate the same motors.
ROBOTS: dict[str, RobotSpec] = {
    # the usual Franka "ready" pose
    "panda": RobotSpec("franka_panda/panda.urdf", "panda_link0", "panda_grasptarget",
                       (0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4),
                       (("panda_finger_joint1", 0.02), ("panda_finger_joint2", 0.02)),
                       # Franka Emika Panda datasheet (robot and interface specifications)
                       (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0),
                       (7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0)),
    "kuka_iiwa": RobotSpec("kuka_iiwa/model.urdf", "lbr_iiwa_link_0", "lbr_iiwa_link_7",
                           (0.0, 0.6, 0.0, -1.4, 0.0, 1.1, 0.0), (),
                           # no public figures: conservative values of the same order as the Panda's
                           (8.0,) * 7, (4000.0,) * 7, armature_kg_m2=(0.1,) * 7),
    "xarm": RobotSpec("xarm/xarm6_robot.urdf", "link_base", "link6",
                      (0.0, -0.3, -0.9, 0.0, 1.2, 0.0), (),
                      # UFACTORY xArm: max joint acceleration 20 rad/s^2 (user manual); jerk conservative
                      (20.0,) * 6, (4000.0,) * 6, armature_kg_m2=(0.1, 0.1, 0.05, 0.02, 0.02, 0.02)),
}


def urdf_path(robot: str) -> str:
    """Absolute path of ``robot``'s URDF inside ``pybullet_data``."""
    import pybullet_data

    if robot not in ROBOTS:
        raise ConfigError(f"unknown robot {robot!r}; allowed: {', '.join(ROBOTS)}")
    return os.path.join(pybullet_data.getDataPath(), ROBOTS[robot].urdf)
