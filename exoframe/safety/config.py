"""The profile's ``[safety]`` table (``Profile.safety``), validated once at load; frozen, unknown keys rejected.

Every limit may be lowered per operator, never raised past the paper's requirement (joint speed 120 deg/s,
acceleration 3.6 rad/s^2, end-effector 200 mm/s), and no detector threshold may be loosened past its documented
default (the sensor check's 1000 deg/s, 5 mm, 10 deg margin and the exo model's joint range; the jam detector's
50 %, 2 deg/s, 5 deg, 0.3 s, 30 %, 0.1 s): a profile can make a detector more sensitive, never switch it off.
Every float is finite. Defaults and their justification: docs/safety.md.

TOML example::

    [safety.master]
    speed_max_deg_s = 100.0
    [safety.slave]
    workspace_min_m = [0.2, -0.4, 0.05]
    workspace_max_m = [0.8, 0.4, 0.8]
    qp_backend = "daqp"
    [safety.jam]
    stall_time_s = 0.3
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from exoframe.exo.urdf_builder import Q_MAX_RAD, Q_MIN_RAD

Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Vec7 = Annotated[list[float], Field(min_length=7, max_length=7)]
#: the exo model's joint range, deg: the widest range a profile's sensor check may use
EXO_Q_MIN_DEG = tuple(round(math.degrees(x), 9) for x in Q_MIN_RAD)
EXO_Q_MAX_DEG = tuple(round(math.degrees(x), 9) for x in Q_MAX_RAD)


class _Strict(BaseModel):
    # NaN and +-inf are refused in every float field (a NaN threshold compares False: the check is off)
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class MasterSafety(_Strict):
    """Operator-side motion limits and the damping that enforces them."""

    speed_max_deg_s: float = Field(120.0, gt=0.0, le=120.0, description="joint speed limit, deg/s (paper: <= 120)")
    accel_max_rad_s2: float = Field(3.6, gt=0.0, le=3.6,
                                    description="joint acceleration limit, rad/s^2 (paper: <= 3.6)")
    soft_fraction: float = Field(0.8, ge=0.0, lt=1.0,
                                 description="fraction of a limit where energy cut-off and damping start ramping in")
    damping_fraction: float = Field(0.25, gt=0.0, le=1.0,
                                    description="limit damping at the speed limit, as a fraction of the joint's "
                                                "torque bound")
    safe_damping_fraction: float = Field(0.1, gt=0.0, le=1.0,
                                         description="safe-state damping at 120 deg/s, fraction of the torque bound "
                                                     "(> 0: a safe state without damping would not bleed off speed)")
    accel_window_s: float = Field(0.05, ge=0.01, le=0.2,
                                  description="window of the least-squares acceleration estimate, s (its lag is "
                                              "half of it; long enough to average the encoders' speed "
                                              "quantisation, short enough to catch a 3.6 rad/s^2 onset)")
    estop_gravity_comp: bool = Field(False, description="add gravity compensation in the e-stop safe state")


class SensorSafety(_Strict):
    """Validation of master readings."""

    joint_margin_deg: float = Field(10.0, ge=0.0, le=10.0, description="allowed excursion past the joint range, "
                                                                       "deg (at most the documented 10)")
    q_min_deg: Vec7 | None = Field(None, description="override of the lower joint range, 7 values, deg (default and "
                                                     "lowest allowed: the exo model's)")
    q_max_deg: Vec7 | None = Field(None, description="override of the upper joint range, 7 values, deg (default and "
                                                     "highest allowed: the exo model's)")
    dq_impossible_deg_s: float = Field(1000.0, gt=0.0, le=1000.0,
                                       description="speed no worn joint can reach: a sensor glitch, deg/s "
                                                   "(at most the documented 1000)")
    arm_jump_max_mm: float = Field(5.0, gt=0.0, le=5.0,
                                   description="largest credible arm-length change between two readings, mm "
                                               "(at most the documented 5)")

    @field_validator("q_min_deg")
    @classmethod
    def _q_min_within_exo(cls, v: list[float] | None) -> list[float] | None:
        if v is not None:
            for j, (x, lo) in enumerate(zip(v, EXO_Q_MIN_DEG)):
                if x < lo:
                    raise ValueError(f"joint {j}: {x} deg is below the exo model's range; allowed: >= {lo:g} deg "
                                     f"(the range is {list(EXO_Q_MIN_DEG)} to {list(EXO_Q_MAX_DEG)} deg)")
        return v

    @field_validator("q_max_deg")
    @classmethod
    def _q_max_within_exo(cls, v: list[float] | None) -> list[float] | None:
        if v is not None:
            for j, (x, hi) in enumerate(zip(v, EXO_Q_MAX_DEG)):
                if x > hi:
                    raise ValueError(f"joint {j}: {x} deg is above the exo model's range; allowed: <= {hi:g} deg "
                                     f"(the range is {list(EXO_Q_MIN_DEG)} to {list(EXO_Q_MAX_DEG)} deg)")
        return v

    @model_validator(mode="after")
    def _q_range(self):
        lo = self.q_min_deg if self.q_min_deg is not None else EXO_Q_MIN_DEG
        hi = self.q_max_deg if self.q_max_deg is not None else EXO_Q_MAX_DEG
        bad = [j for j, (a, b) in enumerate(zip(lo, hi)) if not a < b]
        if bad:
            raise ValueError(f"q_min_deg must be < q_max_deg on every joint; not on joint(s) {bad} "
                             f"(min {list(lo)}, max {list(hi)})")
        return self


def check_qp_backend(name: str) -> None:
    """A ``ValueError`` naming the installed backends unless QP backend ``name`` can be used.

    ``daqp`` (the default) is called directly by the slave's motion filter, so importing it is the whole check
    (~0.01 s); any other backend goes through qpsolvers, whose import tries every solver it knows (0.3-0.5 s,
    osqp's jinja2 among them) and is paid only then, or to list the installed ones in the error."""
    if name == "daqp":
        try:
            import daqp  # noqa: F401
        except ImportError:
            pass
        else:
            return
    import qpsolvers

    if name not in qpsolvers.available_solvers:
        raise ValueError(f"QP backend {name!r} is not installed; installed: {', '.join(qpsolvers.available_solvers)}")


def unit_normal(v) -> list[float]:
    """``v`` (a finite, non-zero 3-vector, any length) as a unit vector; ValueError naming ``surface_normal``
    otherwise. Scaled by its largest component first, so a large but finite vector does not overflow."""
    try:
        xs = [float(x) for x in v]
    except (TypeError, ValueError):
        xs = []
    big = max((abs(x) for x in xs), default=0.0)
    if len(xs) != 3 or not (all(math.isfinite(x) for x in xs) and big > 0.0):
        raise ValueError(f"surface_normal must be a finite, non-zero 3-vector (slave base frame); got {v}")
    u = [x / big for x in xs]
    s = math.sqrt(sum(x * x for x in u))
    return [x / s for x in u]


class SlaveSafety(_Strict):
    """Slave target shaping: QP safety filter, then Ruckig."""

    ee_speed_max_m_s: float = Field(0.2, gt=0.0, le=0.2,
                                    description="end-effector Cartesian speed limit, m/s (paper: 200 mm/s)")
    joint_speed_max_deg_s: float = Field(120.0, gt=0.0, le=120.0,
                                         description="joint speed cap, deg/s (also min'd with the robot's own limit)")
    joint_accel_max_rad_s2: float | None = Field(
        None, gt=0.0, le=100.0, description="cap on the slave's joint acceleration, rad/s^2 (default: the robot's "
                                            "own limits; a value here can only lower them)")
    joint_jerk_max_rad_s3: float | None = Field(
        None, gt=0.0, le=100000.0, description="cap on the slave's joint jerk (Ruckig), rad/s^3 (default: the "
                                               "robot's own limits; a value here can only lower them)")
    joint_margin_deg: float = Field(2.0, ge=0.0, le=30.0, description="kept clear of the robot's joint limits, deg")
    workspace_min_m: Vec3 | None = Field(None, description="workspace box lower corner in the slave base frame, m")
    workspace_max_m: Vec3 | None = Field(None, description="workspace box upper corner in the slave base frame, m")
    barrier_gain_per_s: float = Field(5.0, gt=0.0, le=1000.0,
                                      description="workspace barrier: approach speed <= gain * distance to the "
                                                  "face, 1/s")
    qp_backend: str = Field("daqp", description="qpsolvers backend (daqp meets the 50 us target; osqp is ~60 us)")
    contact_rate_removal: Literal["auto", "normal", "linear", "off"] = Field(
        "auto", description="in contact, the slave command's end-effector rate a torque-controlled slave's damper "
                            "would push with is taken out, so the damper acts on the measured velocity there: "
                            "'normal' only along the contact normal (the slide keeps its rate; needs the slave's "
                            "contact normal or surface_normal), 'auto' (default) 'normal' when a normal is known "
                            "and 'off' otherwise, 'linear' all of it, 'off' none (exoframe.control.contact_rate; "
                            "true/false mean 'linear'/'off')")
    surface_normal: Vec3 | None = Field(
        None, description="the work surface's outward normal in the slave base frame (any length; normalised), "
                          "for contact_rate_removal = 'normal' on a slave that does not report its contacts' "
                          "normal (a real robot); a simulated slave's own contact normal is used first")

    @field_validator("contact_rate_removal", mode="before")
    @classmethod
    def _removal_bool(cls, v):
        if v is True:
            return "linear"
        if v is False:
            return "off"
        return v

    @field_validator("surface_normal")
    @classmethod
    def _unit_normal(cls, v):
        return None if v is None else unit_normal(v)

    def missing_normal(self, slave_cls, slave_name: str) -> str | None:
        """Why ``contact_rate_removal = "normal"`` cannot run on ``slave_cls`` (its class declares no
        ReportsContactNormal and no ``surface_normal`` is stated), or None when it can; read before the robot is
        built (``exoframe run``) and by ``exoframe profile validate``."""
        if (self.contact_rate_removal != "normal" or self.surface_normal is not None
                or getattr(slave_cls, "reports_contact_normal", False)):
            return None
        return (f"[safety.slave] contact_rate_removal = 'normal' needs the contact normal, and slave "
                f"{slave_name!r} does not report one (the ReportsContactNormal capability): state the work "
                "surface's outward normal in the slave base frame as [safety.slave] surface_normal (e.g. [0, 0, 1] "
                "for a table), or set contact_rate_removal = 'auto', 'linear' or 'off'")

    @field_validator("qp_backend")
    @classmethod
    def _installed(cls, v: str) -> str:
        check_qp_backend(v)
        return v

    @model_validator(mode="after")
    def _box(self):
        lo, hi = self.workspace_min_m, self.workspace_max_m
        if (lo is None) != (hi is None):
            raise ValueError("give both workspace_min_m and workspace_max_m, or neither")
        if lo is not None and not all(a < b for a, b in zip(lo, hi)):
            raise ValueError(f"workspace box needs min < max on every axis; got min {lo}, max {hi}")
        return self


class WatchdogSafety(_Strict):
    """Link and device watchdogs, s."""

    master_sample_timeout_s: float = Field(0.005, gt=0.0, le=1.0,
                                           description="slave holds when no fresh MasterSample for this long, s")
    slave_report_timeout_s: float = Field(0.02, gt=0.0, le=1.0,
                                          description="master drops force feedback when no SlaveReport for this "
                                                      "long, s")
    device_timeout_s: float = Field(0.01, gt=0.0, le=1.0, description="device reply timeout, s")


class JamSafety(_Strict):
    """Jam (jamming) detector thresholds."""

    torque_fraction: float = Field(0.5, gt=0.0, le=0.5,
                                   description="'high' commanded torque, as a fraction of the joint's torque bound "
                                               "(at most the documented 0.5)")
    still_speed_deg_s: float = Field(2.0, gt=0.0, le=2.0,
                                     description="below this a joint counts as not moving, deg/s (at most the "
                                                 "documented 2)")
    tracking_error_deg: float = Field(5.0, gt=0.0, le=5.0,
                                      description="tracking error that counts as large, deg (at most the documented 5)")
    stall_time_s: float = Field(0.3, gt=0.0, le=0.3,
                                description="how long the stall condition must hold, s (at most the documented 0.3)")
    mismatch_fraction: float = Field(0.3, gt=0.0, le=0.3,
                                     description="|measured - model torque| threshold, fraction of the torque bound "
                                                 "(at most the documented 0.3)")
    mismatch_time_s: float = Field(0.1, gt=0.0, le=0.1,
                                   description="how long the mismatch must hold, s (at most the documented 0.1)")


class ContactReflexSafety(_Strict):
    """Slave-side contact reflex (:mod:`exoframe.safety.contact_reflex`): thresholds on the measured wrench.

    Defaults (docs/safety.md): 60 N is below the lowest permissible quasi-static contact force of ISO/TS
    15066:2016 Table A.2 (65 N, face; every other body region 110-210 N, the transient limits twice those)
    (libfranka's example ``setDefaultBehavior``, examples_common.cpp, trips the Panda's own reflex at 20 N:
    stricter, for motion without intended contact); 25 N m is that example's upper Cartesian moment threshold.
    A profile may lower both, never raise them.
    """

    force_max_n: float = Field(60.0, gt=0.0, le=60.0,
                               description="reflex above this contact force magnitude |F|, N (at most the "
                                           "documented 60)")
    torque_max_nm: float = Field(25.0, gt=0.0, le=25.0,
                                 description="reflex above this contact moment magnitude |M| about the "
                                             "end-effector, N m (at most the documented 25)")


class RecordingSafety(_Strict):
    """What a failed output write during the run does (exoframe.recording.failures)."""

    on_failure: Literal["safe_state", "run_on"] = Field(
        "safe_state", description="safe_state: the recording_failed fault puts both stations in their safe state; "
                                  "run_on: the session runs on without recording (the failure is still reported)")


class PassivitySafety(_Strict):
    """The time-domain passivity layer on the force path (:mod:`exoframe.control.passivity`, docs/control.md).

    On by default for every feedback strategy; ``enabled = false`` (``--passivity off``) leaves the observers
    logging and the controllers idle."""

    enabled: bool = Field(True, description="the passivity controllers act (false: observe and log only)")
    free_force_n: float = Field(0.5, gt=0.0, le=5.0,
                                description="below this |F| the slave port counts as free and the slave "
                                            "controller's reference offset relaxes, N")
    relax_s: float = Field(0.2, gt=0.0, le=10.0,
                           description="time constant of that relaxation, s (free space: it costs no port energy)")
    bounce_damping_s: float = Field(0.1, ge=0.0, le=1.0,
                                    description="the slave port's bounce governor on the position path, gain tau, s: "
                                                "in the flight after a contact the reference is offset by "
                                                "-tau min(v_n + v_out, 0) n (v_n: the slave's measured speed along "
                                                "the contact normal; v_out: its rebound speed), a normal damping "
                                                "K tau on the approach speed beyond the rebound; 0: off")
    bounce_window_s: float = Field(0.3, ge=0.0, le=5.0,
                                   description="the bounce governor stays on for this long after a contact ends, s")


class SafetyConfig(_Strict):
    """The whole ``[safety]`` table."""

    recording: RecordingSafety = RecordingSafety()

    master: MasterSafety = MasterSafety()
    sensor: SensorSafety = SensorSafety()
    slave: SlaveSafety = SlaveSafety()
    watchdog: WatchdogSafety = WatchdogSafety()
    jam: JamSafety = JamSafety()
    contact_reflex: ContactReflexSafety = ContactReflexSafety()
    passivity: PassivitySafety = PassivitySafety()
