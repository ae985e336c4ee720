"""Builds each station's safety layer from the profile: the session always calls this; no plugin can skip it."""

from __future__ import annotations

import math

import numpy as np

#: slave joint acceleration (rad/s^2) and jerk (rad/s^3) limits for a robot that declares none
DEFAULT_DDQ_MAX = 10.0
DEFAULT_DDDQ_MAX = 5000.0


def make_master_safety(profile, dt_s: float, exo, device):
    """(envelope, sensor_check(state) -> code, arm_tracker or None, report_timeout_s) for the master station."""
    from exoframe.safety.config import safety_config_from_profile
    from exoframe.safety.master_envelope import MasterEnvelope
    from exoframe.safety.sensor_check import MasterSensorCheck

    cfg = safety_config_from_profile(profile)
    envelope = MasterEnvelope(profile, dt_s, config=cfg)
    sc = cfg.sensor
    q_min = np.radians(sc.q_min_deg) if sc.q_min_deg is not None else exo.q_min_rad
    q_max = np.radians(sc.q_max_deg) if sc.q_max_deg is not None else exo.q_max_rad
    checker = MasterSensorCheck(q_min, q_max, dt_s, margin_rad=math.radians(sc.joint_margin_deg),
                                dq_impossible_rad_s=math.radians(sc.dq_impossible_deg_s),
                                arm_jump_max_m=sc.arm_jump_max_mm * 1e-3)

    def sensor_check(state) -> int:
        return checker.check(state.q_rad, state.dq_rad_s, state.arm_lengths_m)

    sensor_check.checker = checker  # type: ignore[attr-defined]
    arm_tracker = None
    from exoframe.session import has_capability
    from exoframe.kinds import ArmLengthSensing

    if has_capability(device, ArmLengthSensing):
        from exoframe.exo.arm_length import LiveArmLength

        arm_tracker = LiveArmLength.from_profile(exo, profile)
    return envelope, sensor_check, arm_tracker, cfg.watchdog.slave_report_timeout_s


def make_slave_filter(profile, dt_s: float, slave):
    """(motion filter, sample_timeout_s) for the slave station, limits from the robot and the profile."""
    from exoframe.safety.config import safety_config_from_profile
    from exoframe.safety.slave_filter import SlaveMotionFilter

    cfg = safety_config_from_profile(profile)
    s = cfg.slave
    n = slave.n_dof
    margin = math.radians(s.joint_margin_deg)
    dq_max = np.minimum(np.asarray(slave.dq_max_rad_s, float), math.radians(s.joint_speed_max_deg_s))
    # the robot's own acceleration / jerk limits (the operator-side 3.6 rad/s^2 is the master's), capped by
    # the profile when it asks for less
    ddq = np.asarray(slave.ddq_max_rad_s2 if slave.ddq_max_rad_s2 is not None else np.full(n, DEFAULT_DDQ_MAX), float)
    dddq = np.asarray(slave.dddq_max_rad_s3 if slave.dddq_max_rad_s3 is not None else np.full(n, DEFAULT_DDDQ_MAX),
                      float)
    if s.joint_accel_max_rad_s2 is not None:
        ddq = np.minimum(ddq, s.joint_accel_max_rad_s2)
    if s.joint_jerk_max_rad_s3 is not None:
        dddq = np.minimum(dddq, s.joint_jerk_max_rad_s3)
    filt = SlaveMotionFilter(n, np.asarray(slave.q_min_rad) + margin, np.asarray(slave.q_max_rad) - margin,
                             dq_max, ddq, dddq, dt_s, slave=slave, config=s)
    return filt, cfg.watchdog.master_sample_timeout_s
