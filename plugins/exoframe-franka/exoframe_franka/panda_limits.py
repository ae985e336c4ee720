"""Franka Panda joint limits and torque limits (Franka's datasheet values for the Panda arm)."""

import numpy as np

JOINT_NAMES = [f"panda_joint{i}" for i in range(1, 8)]
Q_MIN_RAD = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
Q_MAX_RAD = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
DQ_MAX_RAD_S = np.array([2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100])
DDQ_MAX_RAD_S2 = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
DDDQ_MAX_RAD_S3 = np.array([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0])
TAU_MAX_NM = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
#: the usual "ready" posture, rad
READY_RAD = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
#: libfranka's control period, s
CYCLE_S = 0.001


# ---- collision behaviour (set_collision_behavior) ------------------------------------------------------------
#: exoframe's contact reflex at its highest (exoframe.safety.config.ContactReflexSafety: a profile may lower it,
#: never raise it): the robot's own reflex must sit above these so exoframe's trips first
EXOFRAME_REFLEX_FORCE_N = 60.0
EXOFRAME_REFLEX_MOMENT_NM = 25.0
#: the robot's reflex (upper) thresholds: Cartesian force 80 N, a third above exoframe's 60 N reflex and above the
#: C0-C3 forces (first touches up to 52 N on MuJoCo, sustained presses up to 23 N, docs/control.md); moments
#: 35 N m above the reflex's 25 N m; joint torques 80 N m on joints 1-4 (the datasheet's 87 N m limit, less 8 %)
#: and 11 N m on joints 5-7 (of 12 N m). The lower (contact) thresholds sit at 7/8 of them.
COLLISION_UPPER_WRENCH = (80.0, 80.0, 80.0, 35.0, 35.0, 35.0)
COLLISION_LOWER_WRENCH = (70.0, 70.0, 70.0, 30.0, 30.0, 30.0)
COLLISION_UPPER_TORQUE_NM = (80.0, 80.0, 80.0, 80.0, 11.0, 11.0, 11.0)
COLLISION_LOWER_TORQUE_NM = (70.0, 70.0, 70.0, 70.0, 9.5, 9.5, 9.5)
