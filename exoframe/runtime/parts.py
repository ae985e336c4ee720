"""What a station is built from: its plugins and safety layer (:class:`MasterParts`, :class:`SlaveParts`) and
its place in the session (:class:`StationIO`).

:mod:`exoframe.runtime.build` resolves these once from a profile; a station only reads them in its
constructor. Frozen: a station's parts do not change while it runs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable


@dataclass(frozen=True)
class StationIO:
    """A station's connections to the rest of the session.

    Attributes:
        link: this station's link end (:class:`~exoframe.link.base.MasterLinkEnd` or
            :class:`~exoframe.link.base.SlaveLinkEnd`).
        faults: this station's :class:`~exoframe.safety.faults.FaultLog`.
        estop: the latched :class:`~exoframe.safety.estop.Estop` (shared by both stations in one process).
        session_id: the session's identifier (u32), written into every record sent and checked on every
            record received.
        dt_s: tick period, s.
        compute_ns: the stage timers' clock, ns (the session clock's :attr:`~exoframe.clock.Clock.compute_ns`:
            wall time, or on the sim clock the thread's CPU time).
    """

    link: object
    faults: object
    estop: object
    session_id: int
    dt_s: float
    compute_ns: Callable[[], int] = time.perf_counter_ns


@dataclass(frozen=True)
class MasterParts:
    """The master station's plugins, the operator's exo model and the master-side safety layer.

    Attributes:
        device: the :class:`~exoframe.kinds.master.MasterDevice` plugin (not yet started).
        exo: the station's :class:`~exoframe.exo.model.ExoModel`, sized to the profile's arm lengths.
        feedback: the :class:`~exoframe.kinds.feedback.FeedbackStrategy` plugin.
        envelope: the master safety envelope (:class:`~exoframe.safety.master_envelope.MasterEnvelope`).
        sensor_check: callable(state) -> int code (0: reading sound), allocation-free.
        report_timeout_s: slave-report watchdog time, s (no report for longer: force feedback dropped).
        arm_tracker: live arm-length tracker (:class:`~exoframe.exo.arm_length.LiveArmLength`) when the
            device senses arm lengths, else None.
        jam: :class:`~exoframe.safety.jam.JamDetector` on the exoskeleton joints, or None.
        senses_torque: the device's torque-sensing capability (its ``tau_measured_nm`` is real), checked once.
    """

    device: object
    exo: object
    feedback: object
    envelope: object
    sensor_check: object
    report_timeout_s: float
    arm_tracker: object = None
    jam: object = None
    senses_torque: bool = False


@dataclass(frozen=True)
class SlaveParts:
    """The slave station's plugins and the slave-side safety layer.

    Attributes:
        slave: the :class:`~exoframe.kinds.slave.SlaveRobot` plugin, already started.
        mapping: the :class:`~exoframe.kinds.mapping.Mapping` plugin.
        motion_filter: the slave-side safety filter (``reset(q)``, ``apply(q_req, q_out, dq_out)``), e.g.
            :class:`~exoframe.safety.slave_filter.SlaveMotionFilter`.
        sample_timeout_s: master-sample watchdog time, s (no sample for longer: the slave holds).
        reports_wrench: the robot's wrench capability (its ``wrench_n`` is a real estimate), checked once.
        jam: :class:`~exoframe.safety.jam.JamDetector` on the slave joints (commanded vs measured), or None.
        contact_reflex: :class:`~exoframe.safety.contact_reflex.ContactReflex` from the profile (None: its
            documented defaults; a slave that reports a wrench always has one).
        passivity: the profile's ``[safety.passivity]`` table (:class:`~exoframe.safety.config.PassivitySafety`;
            None: its defaults, the layer on).
        contact_rate_removal: ``[safety.slave] contact_rate_removal``: ``"off"``, ``"normal"`` or ``"linear"``:
            in contact the command's end-effector rate (along the contact normal, or all of it) is taken out
            (:mod:`exoframe.control.contact_rate`).
        surface_normal: ``[safety.slave] surface_normal``: the stated work surface's unit normal (slave base
            frame), or None: the ``"normal"`` removal's normal when the slave does not report one.
    """

    slave: object
    mapping: object
    motion_filter: object
    sample_timeout_s: float
    reports_wrench: bool = False
    jam: object = None
    contact_reflex: object = None
    passivity: object = None
    contact_rate_removal: str = "off"
    surface_normal: object = None
