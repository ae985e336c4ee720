"""Build stations from a profile: resolve the plugins, the operator's exo model, the safety layer and the link.

Every station is built here, whatever runs it (an in-process :class:`~exoframe.runtime.session.Session`, a
networked station, the bench), so the safety layer is always part of it: no plugin can skip it.
"""

from __future__ import annotations

import math
import sys
import time
import zlib

import numpy as np

from exoframe import registry
from exoframe.clock import make_clock
from exoframe.exceptions import ConfigError, StartupError
from exoframe.kinds import ReportsWrench
from exoframe.kinds.capabilities import has_capability
from exoframe.kinds.feedback import FeedbackContext
from exoframe.kinds.mapping import MappingContext
from exoframe.kinds.master import MasterContext
from exoframe.kinds.slave import SlaveContext
from exoframe.link.inprocess import InProcessLink
from exoframe.runtime.master import MasterStation
from exoframe.runtime.parts import MasterParts, SlaveParts, StationIO
from exoframe.runtime.session import RunOptions, Session
from exoframe.runtime.signals import checkpoint
from exoframe.runtime.slave import SlaveStation

#: slave joint acceleration (rad/s^2) and jerk (rad/s^3) limits for a robot that declares none
DEFAULT_DDQ_MAX = 10.0
DEFAULT_DDDQ_MAX = 5000.0


def make_master_safety(profile, dt_s: float, exo, device):
    """(envelope, sensor_check(state) -> code, arm_tracker or None, report_timeout_s) for the master station."""
    from exoframe.safety.master_envelope import MasterEnvelope
    from exoframe.safety.sensor_check import MasterSensorCheck

    cfg = profile.safety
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
    from exoframe.kinds import ArmLengthSensing

    if has_capability(device, ArmLengthSensing):
        from exoframe.exo.arm_length import LiveArmLength

        arm_tracker = LiveArmLength.from_profile(exo, profile)
    return envelope, sensor_check, arm_tracker, cfg.watchdog.slave_report_timeout_s


def make_slave_filter(profile, dt_s: float, slave):
    """(motion filter, sample_timeout_s) for the slave station, limits from the robot and the profile."""
    from exoframe.safety.slave_filter import SlaveMotionFilter

    cfg = profile.safety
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


def _bring_up(what: str, fn, *args):
    """``fn(*args)`` (a plugin's constructor or ``start``); an error names the plugin: a :class:`StartupError`
    ``"<what> failed: <Type>: <message>"`` chained to the plugin's own exception."""
    try:
        return fn(*args)
    except Exception as err:
        raise StartupError(f"{what} failed: {type(err).__name__}: {err}") from err


def _check_scene(scene, where: str) -> None:
    """A bad scene table refused before any robot is built, naming where it came from (flag or profile)."""
    from exoframe.kinds.scene import SceneError, parse_scene

    if scene:
        try:
            parse_scene(scene)
        except SceneError as err:
            raise SceneError(f"{where}: {err}") from None


def _choice(opts: RunOptions, profile, kind: str):
    key = kind.rstrip("s")  # masters -> master, slaves -> slave, mappings -> mapping, feedback
    pc = getattr(profile.plugins, key)
    name = getattr(opts, key) or pc.name
    cfg = getattr(opts, f"{key}_config")
    where = f"--{key}-config"  # an error names where the values came from: the flag, the profile, the defaults
    if cfg is None:
        cfg = pc.config if name == pc.name else {}
        where = f"profile {profile.name!r} [plugins.{key}.config]" if name == pc.name else f"--{key} {name}'s defaults"
    cls = registry.load_plugin(kind, name)
    return cls, registry.make_config(kind, cls, cfg, where=where)


def build_master_station(profile, opts: RunOptions, dt_s: float, clock, link_end, session_id: int, faults,
                         estop) -> MasterStation:
    """The master station: device, the operator's exo model, feedback strategy, safety envelope."""
    from exoframe.kinds import TorqueSensing
    from exoframe.safety.gain_bounds import PROFILE_RATE_HZ, gain_errors
    from exoframe.safety.jam import JamDetector

    unstable = gain_errors(profile.gains.kp_nm_per_rad, profile.gains.kd_nm_s_per_rad, 1.0 / dt_s)
    if unstable and dt_s <= 1.0 / PROFILE_RATE_HZ + 1e-12:  # cannot happen: the profile passed at 500 Hz
        raise ConfigError(f"profile {profile.name}: " + "; ".join(unstable))
    if unstable:  # a slower run has a narrower stable range (the bound is for the lightest posture): said once
        print(f"warning: profile {profile.name} at {1.0 / dt_s:g} Hz: {unstable[0]}"
              + (f" (and {len(unstable) - 1} more)" if len(unstable) > 1 else ""), file=sys.stderr)
    m_cls, m_cfg = _choice(opts, profile, "masters")
    fb_cls, fb_cfg = _choice(opts, profile, "feedback")
    from exoframe.identification.calfile import station_exo_model

    # the controller's model: the device calibration the profile names, else the nominal model
    exo = station_exo_model(profile)
    from exoframe.control.friction_ff import from_profile as friction_ff_from_profile

    friction_ff = friction_ff_from_profile(profile)  # checked before the device is brought up
    device = _bring_up(f"master device {m_cls.plugin_name!r}", m_cls, m_cfg,
                       MasterContext(profile=profile, dt_s=dt_s, clock=clock, extras=dict(opts.extras),
                                     exo=station_exo_model(profile)))
    try:
        checkpoint("build:master_device")
        feedback = _bring_up(f"feedback strategy {fb_cls.plugin_name!r}", fb_cls, fb_cfg,
                             FeedbackContext(dt_s=dt_s, profile=profile))
        checkpoint("build:feedback")
        envelope, sensor_check, arm_tracker, report_timeout = make_master_safety(profile, dt_s, exo, device)
        checkpoint("build:master_safety")
    except BaseException:
        device.close()
        raise
    jam = JamDetector(envelope.tau_max_nm, profile.safety.jam)
    parts = MasterParts(device=device, exo=exo, feedback=feedback, envelope=envelope, sensor_check=sensor_check,
                        report_timeout_s=report_timeout, arm_tracker=arm_tracker, jam=jam,
                        senses_torque=has_capability(device, TorqueSensing))
    station = MasterStation(profile, parts, StationIO(link=link_end, faults=faults, estop=estop,
                                                   session_id=session_id, dt_s=dt_s, compute_ns=clock.compute_ns))
    station.friction_ff = friction_ff  # None unless the profile enables it
    return station


def build_slave_station(profile, opts: RunOptions, dt_s: float, clock, link_end, session_id: int, faults,
                        estop) -> SlaveStation:
    """The slave station: robot (started), mapping, slave-side motion filter and watchdog."""
    from exoframe.safety.contact_reflex import ContactReflex
    from exoframe.safety.jam import JamDetector

    s_cls, s_cfg = _choice(opts, profile, "slaves")
    map_cls, map_cfg = _choice(opts, profile, "mappings")
    scene = opts.scene if opts.scene is not None else profile.scene
    _check_scene(scene, "--scene" if opts.scene is not None else f"profile {profile.name!r} [scene]")
    _check_contact_normal(profile, s_cls)
    slave = _bring_up(f"slave robot {s_cls.plugin_name!r}", s_cls, s_cfg,
                      SlaveContext(dt_s=dt_s, clock=clock, scene=scene, extras=dict(opts.extras)))
    try:
        checkpoint("build:slave")
        _bring_up(f"slave robot {s_cls.plugin_name!r} start()", slave.start)
        checkpoint("build:slave_started")
        mapping = _bring_up(f"mapping {map_cls.plugin_name!r}", map_cls, map_cfg,
                            MappingContext(slave=slave, scale=profile.teleop.scale, dt_s=dt_s, profile=profile))
        checkpoint("build:mapping")
        motion_filter, sample_timeout = make_slave_filter(profile, dt_s, slave)
    except BaseException:
        slave.close()
        raise
    jam = JamDetector(np.ones(slave.n_dof), profile.safety.jam)
    parts = SlaveParts(slave=slave, mapping=mapping, motion_filter=motion_filter, sample_timeout_s=sample_timeout,
                       reports_wrench=has_capability(slave, ReportsWrench), jam=jam,
                       contact_reflex=ContactReflex(profile.safety.contact_reflex),
                       passivity=profile.safety.passivity,
                       contact_rate_removal=profile.safety.slave.contact_rate_removal,
                       surface_normal=profile.safety.slave.surface_normal)
    try:
        return SlaveStation(parts, StationIO(link=link_end, faults=faults, estop=estop, session_id=session_id,
                                             dt_s=dt_s, compute_ns=clock.compute_ns))
    except BaseException:  # e.g. a ConfigError of its guards: the started robot is closed, not left energised
        slave.close()
        raise


def _check_contact_normal(profile, s_cls) -> None:
    """``contact_rate_removal = "normal"`` needs a contact normal: the slave's own (its class declares
    ReportsContactNormal) or a stated ``surface_normal``. Checked before the robot is brought up."""
    why = profile.safety.slave.missing_normal(s_cls, s_cls.plugin_name)
    if why:
        raise ConfigError(f"profile {profile.name!r}: {why}")


def make_estop(faults):
    """A latched e-stop whose every trigger (signal, key, link, hardware) is a fault record in ``faults``."""
    from exoframe.safety import faults as F
    from exoframe.safety.estop import Estop

    def on_trigger(source: str, t_s: float) -> None:
        faults.raise_fault(t_s, f"estop:{source}", F.ESTOP, f"e-stop ({source})")

    return Estop(on_trigger=on_trigger)


def plugin_names(master: MasterStation | None, slave: SlaveStation | None) -> dict:
    """The entry-point names of the plugins in use."""
    out = {}
    if master is not None:
        out.update(master=master.device.plugin_name, feedback=master.feedback.plugin_name)
    if slave is not None:
        out.update(slave=slave.slave.plugin_name, mapping=slave.mapping.plugin_name)
    return out


def build_session(profile, opts: RunOptions, on_fault=None) -> Session:
    """Resolve plugins, build the model, the safety layer, the in-process link and both stations.

    With ``opts.out_dir`` (and recording) the output directory is created, checked writable and cleared of a
    previous run's files first, before any plugin is built (:func:`~exoframe.runtime.outputs.prepare_out_dir`).
    A plugin that fails to construct or start is a :class:`~exoframe.exceptions.StartupError` naming it; every
    plugin already started is stopped.
    """
    from exoframe.runtime.placement import CpuPlacement
    from exoframe.runtime.realtime import RealtimeScheduling

    realtime = RealtimeScheduling(opts.realtime, opts.realtime_priority)  # a bad mode is refused before any plugin
    placement = CpuPlacement.from_options(opts)
    placement.enter_side()  # a refused ``require``: before any plugin; children spawned from here are placed
    try:
        return _build_session(profile, opts, on_fault, realtime, placement)
    except BaseException:
        placement.exit()
        raise


def _build_session(profile, opts, on_fault, realtime, placement) -> Session:
    from exoframe.safety.faults import FaultLog

    if opts.out_dir is not None and opts.record:
        from exoframe.runtime.outputs import prepare_out_dir

        prepare_out_dir(opts.out_dir)

    clock = make_clock(opts.clock, opts.rate_hz, opts.spin_s, opts.compute_basis)
    checkpoint("build:clock")
    dt = clock.dt_s
    session_id = zlib.crc32(f"{profile.name}:{time.time_ns()}".encode()) & 0xFFFFFFFF
    faults_m = FaultLog("master", on_fault)
    faults_s = FaultLog("slave", on_fault)
    estop = make_estop(faults_m)  # one button for both stations in one process: reaches both within the tick
    link = InProcessLink(opts.link_delay_ticks)
    slave_st = build_slave_station(profile, opts, dt, clock, link.slave, session_id, faults_s, estop)
    try:
        master = build_master_station(profile, opts, dt, clock, link.master, session_id, faults_m, estop)
    except BaseException:
        slave_st.shutdown()
        raise
    try:
        session = Session(profile, opts, master, slave_st, clock, link, plugin_names(master, slave_st), faults_m,
                          faults_s, estop, realtime, placement)
        try:
            checkpoint("build:recorder")
        except BaseException:
            if session.recorder is not None:
                session.recorder.abandon()  # its process writes what it has and exits
            raise
        return session
    except BaseException:
        master.shutdown()
        slave_st.shutdown()
        raise
