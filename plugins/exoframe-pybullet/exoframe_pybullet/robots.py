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
    """

    urdf: str
    base_frame: str
    ee_frame: str
    ready_rad: tuple[float, ...]
    locked: tuple[tuple[str, float], ...] = ()
    ddq_max: tuple[float, ...] = ()
    dddq_max: tuple[float, ...] = ()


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
                           (8.0,) * 7, (4000.0,) * 7),
    "xarm": RobotSpec("xarm/xarm6_robot.urdf", "link_base", "link6",
                      (0.0, -0.3, -0.9, 0.0, 1.2, 0.0), (),
                      # UFACTORY xArm: max joint acceleration 20 rad/s^2 (user manual); jerk conservative
                      (20.0,) * 6, (4000.0,) * 6),
}


def urdf_path(robot: str) -> str:
    """Absolute path of ``robot``'s URDF inside ``pybullet_data``."""
    import pybullet_data

    if robot not in ROBOTS:
        raise ConfigError(f"unknown robot {robot!r}; allowed: {', '.join(ROBOTS)}")
    return os.path.join(pybullet_data.getDataPath(), ROBOTS[robot].urdf)
