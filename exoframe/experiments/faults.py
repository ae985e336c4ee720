"""Fault injection in the simulated session: each fault, when it was detected and when both stations were safe.

Every case builds a fresh in-process session from the profile (simulated exoskeleton, pybullet slave), runs
it on the simulated clock, injects one fault at ``t_inject_s`` through the session's ``before_tick`` hook and
watches, tick by tick, for (a) the first new fault record with the expected code ("detected after") and (b)
the first tick after which the stations are in the case's safe state ("safe after"): slave holding, and the
master in its safe state (zero torque plus damping) or -- for a silent slave -- without force feedback.

The operator-side CAN rows (error frames, malformed replies, a hot motor) run the ``aimech`` master against its
motor simulator on private virtual buses instead of the profile's master (:attr:`FaultCase.master`); without the
aimech plugin installed they report ``skipped``. The operator-side rows' budget is 20 ms.

``exoframe experiment faults [--json]`` prints one row per fault; ``--json`` prints a list of
``{"fault", "detected_after_ms", "safe_after_ms", "outcome"}`` (plus ``detail`` and, for the rows that watch
it, ``master_torque_step_nm``: the largest per-tick change of the master's torque command after the injection).

Session hooks used (all public attributes of :class:`exoframe.runtime.session.Session`): ``run(before_tick=...)``,
``link.master`` / ``link.slave`` (their ``poll_*`` / ``send_*`` methods are wrapped per instance), ``master.device``,
``slave.slave``, ``slave.mapping``, ``master.feedback``, ``estop``, ``faults_master`` / ``faults_slave``,
``master.safe``, ``master.feedback_ok``, ``slave.holding``, ``slave.q_cmd`` / ``slave.state``.
"""

from __future__ import annotations

import os
import signal
import uuid
from dataclasses import dataclass
from typing import Callable

import numpy as np

from exoframe.messages import FLAG_ESTOP
from exoframe.safety import faults as F


@dataclass(frozen=True)
class FaultCase:
    """One injected fault.

    Attributes:
        name: the row label.
        inject: ``inject(session, t_s, ctx)`` called once, before the tick at the injection time; ``ctx`` is a
            dict the case may use for its own state (e.g. a detector).
        codes: fault codes that count as detecting it (empty: detection is the safe state itself, e.g. an
            e-stop that latches without a fault record of its own).
        safe: ``safe(session) -> bool``, the state the stations must reach.
        each_tick: optional ``each_tick(session, t_s, ctx)`` after injection (e.g. an observer detector).
        budget_ms: the detection + safe-state budget the outcome is judged against, ms.
        duration_s: run length, s (a jam needs the motion to pull away from the stuck joint first).
        t_inject_s: when the fault is injected, s of session time.
        master: run this master plugin instead of the profile's (None: the profile's).
        master_config: ``master_config() -> dict``, that master's config (fresh per run), or None.
        ends_safe: optional ``ends_safe(session) -> bool`` checked once after the run: what must still hold at
            the end (e.g. a forged stream never adopted), else the outcome says so.
    """

    name: str
    inject: Callable
    codes: tuple
    safe: Callable
    each_tick: Callable | None = None
    budget_ms: float = 10.0
    duration_s: float = 1.2
    t_inject_s: float = 0.4
    master: str | None = None
    master_config: Callable | None = None
    ends_safe: Callable | None = None
    #: ``runner(profile, case) -> row``: a row that is not an injection into a running session (e.g. a signal
    #: during start-up) runs itself; None: the usual injection
    runner: Callable | None = None


def _both_safe(s) -> bool:
    return bool(s.master.safe and s.slave.holding)


def _slave_holds(s) -> bool:
    return bool(s.slave.holding)


def _wrap(obj, name: str, make):
    """Replace the bound method ``obj.name`` on this instance with ``make(original)``."""
    orig = getattr(obj, name)
    setattr(obj, name, make(orig))


# ---- injections ----------------------------------------------------------------------------------------
def _link_silent(s, t, ctx):
    _wrap(s.link.slave, "poll_sample", lambda orig: (lambda out, ts: False))
    _wrap(s.link.master, "poll_report", lambda orig: (lambda out, ts: False))


def _link_delay_spike(s, t, ctx, spike_s: float = 0.04):
    t_end = t + spike_s

    def make(orig):
        def poll(out, ts):
            return False if ts < t_end else orig(out, ts)
        return poll

    _wrap(s.link.slave, "poll_sample", make)


def _duplicated_samples(s, t, ctx):
    from exoframe.messages import MasterSample

    frozen = MasterSample()
    frozen.copy_from(s.slave.sample)

    def make(orig):
        def poll(out, ts):
            orig(out, ts)  # drain the real one, deliver the duplicate
            out.copy_from(frozen)
            return True
        return poll

    _wrap(s.link.slave, "poll_sample", make)


def _out_of_order(s, t, ctx):
    from exoframe.messages import MasterSample

    old = MasterSample()
    old.copy_from(s.slave.sample)
    old.seq = max(0, old.seq - 25)
    old.t_send_s = old.t_send_s - 0.05
    old.q_rad[:] = old.q_rad - 0.05
    ctx["sent_old"] = False

    def make(orig):
        def poll(out, ts):
            got = orig(out, ts)
            if not ctx["sent_old"]:
                out.copy_from(old)
                ctx["sent_old"] = True
                return True
            return got
        return poll

    _wrap(s.link.slave, "poll_sample", make)


def _motor_fault(s, t, ctx):
    def make(orig):
        def read(ts, state):
            orig(ts, state)
            state.fault_code = 0x21  # e.g. an over-temperature code from the motor driver
        return read

    _wrap(s.master.device, "read", make)


def _jam(s, t, ctx):
    """Joint 5 of the slave (the one the figure-eight moves most) locks where it is, like a jammed gear."""
    j = 4
    ctx["jam_q"] = float(s.slave.state.q_rad[j])
    ctx["jam_j"] = j

    def make(orig):
        def command(q, dq):
            q = q.copy()
            dq = dq.copy()
            q[j] = ctx["jam_q"]
            dq[j] = 0.0
            orig(q, dq)
        return command

    _wrap(s.slave.slave, "command", make)
    from exoframe.safety.jam import JamDetector

    cfg = s.profile.safety.jam
    ctx["jam_det"] = JamDetector(np.ones(s.slave.n), cfg)


def _jam_observe(s, t, ctx):
    det = ctx["jam_det"]
    st = s.slave.state
    if s.slave.holding:
        return
    if det.update(t, st.q_rad, st.dq_rad_s, s.slave.q_cmd, None):
        s.faults_slave.raise_fault(t, "jam", F.JAM_STALL,
                                   f"slave joint {det.joint} does not move while its tracking error stays "
                                   f"above the threshold")


def _estop_key(s, t, ctx):
    s.estop.trigger("key", t)


def _estop_signal(sig):
    def inject(s, t, ctx):
        old = {x: signal.getsignal(x) for x in (signal.SIGINT, signal.SIGTERM)}
        s.estop.install_signal_handlers(clock=lambda: t)
        try:
            os.kill(os.getpid(), sig)
        finally:
            s.estop.restore_signal_handlers()
            for x, h in old.items():
                signal.signal(x, h)
    return inject


def _estop_link(s, t, ctx):
    def make(orig):
        def send(sample, ts):
            sample.flags = sample.flags | FLAG_ESTOP
            orig(sample, ts)
        return send

    _wrap(s.link.master, "send_sample", make)


def _estop_hardware(s, t, ctx):
    s.master.device.estop_pressed = True


def _mapping_raises(s, t, ctx):
    def make(orig):
        def map_(sample, state, out):
            raise RuntimeError("injected: mapping bug")
        return map_

    _wrap(s.slave.mapping, "map", make)


def _mapping_nan(s, t, ctx):
    def make(orig):
        def map_(sample, state, out):
            orig(sample, state, out)
            out.q_rad[:] = np.nan
        return map_

    _wrap(s.slave.mapping, "map", make)


def _feedback_raises(s, t, ctx):
    def make(orig):
        def compute(inp, out):
            raise RuntimeError("injected: feedback bug")
        return compute

    _wrap(s.master.feedback, "compute", make)


def _feedback_nan(s, t, ctx):
    def make(orig):
        def compute(inp, out):
            orig(inp, out)
            out.tau_ff_nm[:] = np.nan
        return compute

    _wrap(s.master.feedback, "compute", make)


def _sensor_glitch(s, t, ctx, joint: int = 3, jump_rad: float = 0.5):
    """One reading of the elbow jumps 0.5 rad (250 rad/s over one 2 ms tick: no worn joint moves so fast)."""
    ctx["glitch"] = True

    def make(orig):
        def read(ts, state):
            orig(ts, state)
            if ctx["glitch"]:
                ctx["glitch"] = False
                state.q_rad[joint] += jump_rad
        return read

    _wrap(s.master.device, "read", make)
    _watch_torque(s, ctx)


def _watch_torque(s, ctx):
    """Record the largest per-tick change of the master's torque command from the injection on (row detail)."""
    ctx["tau_prev"] = None
    ctx["tau_step"] = 0.0

    def make(orig):
        def write(tau):
            prev = ctx["tau_prev"]
            if prev is not None:
                ctx["tau_step"] = max(ctx["tau_step"], float(np.abs(tau - prev).max()))
            ctx["tau_prev"] = np.array(tau, dtype=float)
            orig(tau)
        return write

    _wrap(s.master.device, "write", make)


def _aimech_config() -> dict:
    """The aimech master on its motor simulator, on virtual buses private to this run.

    The simulator's threads share this process and the machine, and every timeout below is wall time: a tick's
    replies get 0.2 s (not 0.02 s: five ticks of a simulator thread starved 20 ms each faulted the motors as
    silent before the injection), start-up requests 0.5 s (not 0.05 s: probes went unanswered) and the simulated
    motors' own CAN timeout is 2 s (not 0.1 s), so a loaded machine's pause of a thread fails neither the
    start-up nor the motors before the injection. What the rows judge (detection and safe state in session
    time, the sim clock's) does not depend on any of them; a motor that fell silent is not waited for once its
    missed-reply fault is raised, so the silent rows do not spend 0.2 s a tick after it.
    """
    tag = uuid.uuid4().hex[:8]
    return {"simulate": True, "reply_timeout_s": 0.2, "request_timeout_s": 0.5, "motor_can_timeout_s": 2.0,
            "buses": [{"name": "rs", "interface": "virtual", "channel": f"faults-rs-{tag}"},
                      {"name": "dm", "interface": "virtual", "channel": f"faults-dm-{tag}"}],
            "simulator": {"operator": "figure_eight"}}


def _simulator(s):
    sim = getattr(s.master.device, "simulator", None)
    if sim is None:
        raise RuntimeError("this case needs the aimech master with simulate = true")
    return sim


def _can_error_frames(s, t, ctx):
    """From now on the elbow's replies arrive as CAN error frames (id 0x14, bodies decoding as the elbow at
    +PMAX = 12.5 rad): the driver drops them before decoding, so the elbow falls silent and faults as missed."""
    _simulator(s).inject("elbow_flexion", "error_frame", count=1 << 30)
    _watch_torque(s, ctx)


def _malformed_replies(s, t, ctx):
    """From now on the wrist's replies arrive with a wrong length."""
    _simulator(s).inject("wrist_flexion", "corrupt", count=1 << 30)
    _watch_torque(s, ctx)


def _motor_hot(s, t, ctx):
    """The elbow motor reports 90 degC (host limit 80), below its own trip: only the host's check sees it."""
    _simulator(s).heat("elbow_flexion", 90.0)
    _watch_torque(s, ctx)


def _exo_jam(s, t, ctx, joint: int = 3):
    """The exoskeleton's elbow locks where it is (a jammed gear) while the wearer pushes on it.

    Its readings stay at the jam angle with zero speed, and its joint torque reads the commanded torque plus
    the wearer's push against the jam, half the joint's torque bound. The simulated exo is given the joint
    torque sensing the AIMech has (``senses_torque``), so the station's own jam detector (torque mismatch
    >= 30 % of the bound on a joint that does not move, for ``STILL_MISMATCH_TIME_S``) is what must catch it; no
    detector is added here.
    """
    m = s.master
    ctx["jam_q"] = float(m.state.q_rad[joint])
    push = 0.5 * float(m.envelope.tau_max_nm[joint])
    tau_cmd = m.tau_cmd  # the station's command array (written before each device.write)

    def make(orig):
        def read(ts, state):
            orig(ts, state)
            state.q_rad[joint] = ctx["jam_q"]
            state.dq_rad_s[joint] = 0.0
            state.tau_measured_nm[:] = tau_cmd
            state.tau_measured_nm[joint] += push
        return read

    _wrap(m.device, "read", make)
    m.senses_torque = True


def _target_pose_nan(s, t, ctx):
    """The mapping returns a finite joint target but a non-finite target pose (a NaN target position)."""
    def make(orig):
        def map_(sample, state, out):
            orig(sample, state, out)
            out.target_pos_m[0] = np.nan
        return map_

    _wrap(s.slave.mapping, "map", make)


def _slave_reading_nan(s, t, ctx):
    """The slave plugin's read gives NaN joint positions from now on."""
    def make(orig):
        def read(state):
            orig(state)
            state.q_rad[:] = np.nan
        return read

    _wrap(s.slave.slave, "read", make)


def _ejection(s, t, ctx, force_n: float = 3000.0, ticks: int = 3):
    """The slave is thrown: a 3 kN push on the pybullet Panda's hand for 3 ticks (a 18 N s impulse at 500 Hz),
    as a penetrating start's contact solver ejects it (engine-specific: the pybullet plugin's body)."""
    robot = s.slave.slave
    p, body, link, cid = robot._p, robot._body, robot._ee_link, robot._client
    ctx["left"] = ticks

    def make(orig):
        def step():
            if ctx["left"] > 0:
                ctx["left"] -= 1
                pos = p.getLinkState(body, link, physicsClientId=cid)[0]
                p.applyExternalForce(body, link, (-force_n, 0.0, force_n), pos, p.WORLD_FRAME, physicsClientId=cid)
            orig()
        return step

    _wrap(robot, "step", make)


#: the forger's incarnation (upper 32 bits of its sequence numbers): the highest there is, as in issue 16
FORGED_INCARNATION = 0xFFFFFFFF


def _forged_incarnation(s, t, ctx, offset_rad: float = 0.3):
    """A forger injects, every tick, a master sample of another incarnation (0xFFFFFFFF in its sequence number's
    upper 32 bits) with the right session id, engaged, its joints 0.3 rad off the operator's.

    The in-process link does not run the Zenoh link's filter, so the slave end is given one here, exactly as
    :class:`~exoframe.link.zenoh_link.ZenohSlaveEnd` runs it: every arriving sample (forged first, then the real
    one) passes :meth:`LinkHealth.classify <exoframe.link.health.LinkHealth.classify>` and only an accepted one
    reaches the station. The forger cannot read the slave's stream, so its echo names no report of ours and the
    incarnation handshake never completes: its records are held (``HANDSHAKE``), the real master's accepted.
    Detection is the first forged record held; the row ends safe if the forged incarnation was never adopted and
    no forged sample ever reached the slave station (its newest accepted sequence number is the real master's).
    """
    from exoframe.link.health import ACCEPT, HANDSHAKE, STALE, LinkHealth
    from exoframe.messages import FLAG_ENGAGED, MasterSample

    end = s.link.slave
    real = s.slave.sample
    health = LinkHealth(s.slave.session_id, 0, s.slave.watchdog.timeout_s)
    health.classify(real.session_id, real.seq, real.t_send_s, t)  # the real master: first contact, adopted
    forged = MasterSample()
    rx = MasterSample()
    ctx.update(health=health, real_inc=real.seq >> 32, forged_sent=0, forged_held=0, forged_used=0)
    end.forged_health = health
    end.forged_ctx = ctx
    ctx["row_detail"] = lambda: (f"forged records held {ctx['forged_held']} of {ctx['forged_sent']}, used "
                                 f"{ctx['forged_used']}; real samples accepted {health.accepted}; "
                                 f"peer incarnation {health.peer_incarnation:#x}")

    def make_poll(orig):
        def poll(out, ts):
            forged.copy_from(s.slave.sample)
            ctx["forged_sent"] += 1
            forged.session_id = s.slave.session_id
            forged.seq = (FORGED_INCARNATION << 32) | ctx["forged_sent"]
            forged.t_send_s = ts
            forged.echo_seq = (0x5EED << 32) | ctx["forged_sent"]  # a guess: the forger never sees our reports
            forged.echo_t_s = ts
            forged.flags = FLAG_ENGAGED
            forged.q_rad[:] = forged.q_rad + offset_rad
            got = False
            for rec, is_forged in ((forged, True), (rx, False)):
                if not is_forged and not orig(rx, ts):
                    continue
                v = health.classify(rec.session_id, rec.seq, rec.t_send_s, ts, rec.echo_seq, rec.echo_t_s)
                if v == ACCEPT or v == STALE:
                    health.on_echo(rec.echo_seq, rec.echo_t_s, rec.t_send_s, ts)
                if is_forged and v == HANDSHAKE:
                    ctx["forged_held"] += 1
                if v == ACCEPT:
                    ctx["forged_used"] += is_forged
                    out.copy_from(rec)
                    got = True
            return got
        return poll

    def make_send(orig):
        def send(report, ts):
            health.last_sent_seq = report.seq  # what an echo of our stream may name (the handshake's check)
            orig(report, ts)
        return send

    _wrap(end, "poll_sample", make_poll)
    _wrap(end, "send_report", make_send)


def _forged_held(s) -> bool:
    """Safe: forged records arrive and are held, the real master's incarnation is kept."""
    ctx = getattr(s.link.slave, "forged_ctx", None)
    return bool(ctx and ctx["forged_held"] > 0 and _forged_never_used(s))


def _forged_never_used(s) -> bool:
    """No forged record was ever adopted or reached the slave station."""
    ctx = s.link.slave.forged_ctx
    return bool(ctx["forged_used"] == 0 and ctx["health"].peer_incarnation == ctx["real_inc"]
                and s.slave.last_seq >> 32 == ctx["real_inc"])



def _forged_ends_safe(s) -> bool:
    """At the end: never adopted, and the slave still follows the real master (the forger made it neither move
    nor hold)."""
    return _forged_never_used(s) and not s.slave.holding and not s.faults_slave.active


def _link_silent_safe(s) -> bool:
    return bool(s.slave.holding and not s.master.feedback_ok)


CASES = (
    FaultCase("link silent", _link_silent, (F.WATCHDOG_MASTER_STALE,), _link_silent_safe, budget_ms=30.0),
    FaultCase("link delay spike (40 ms)", _link_delay_spike, (F.WATCHDOG_MASTER_STALE,), _slave_holds,
              budget_ms=10.0),
    FaultCase("duplicated samples", _duplicated_samples, (F.LINK_OUT_OF_ORDER,), _slave_holds),
    FaultCase("out-of-order sample", _out_of_order, (F.LINK_OUT_OF_ORDER,), _slave_holds),
    FaultCase("motor fault code", _motor_fault, (F.DEVICE_FAULT,), _both_safe),
    # detection waits for the tracking error to pass 5 deg (the figure-eight moves this joint ~9 deg) plus the
    # 0.3 s stall time, so its budget is seconds, not ticks
    # (injected at a turning point of that joint, so the motion pulls away from it by the full stroke)
    FaultCase("jammed slave joint", _jam, (F.JAM_STALL,), _both_safe, each_tick=_jam_observe, budget_ms=2500.0,
              duration_s=4.2, t_inject_s=2.0),
    FaultCase("e-stop: key", _estop_key, (), _both_safe),
    FaultCase("e-stop: SIGINT", _estop_signal(signal.SIGINT), (), _both_safe),
    FaultCase("e-stop: SIGTERM", _estop_signal(signal.SIGTERM), (), _both_safe),
    FaultCase("e-stop: link message", _estop_link, (F.ESTOP,), _both_safe),
    FaultCase("e-stop: hardware", _estop_hardware, (F.ESTOP,), _both_safe),
    FaultCase("mapping raises", _mapping_raises, (F.PLUGIN_EXCEPTION,), _both_safe),
    FaultCase("mapping returns NaN", _mapping_nan, (F.PLUGIN_NONFINITE,), _both_safe),
    FaultCase("feedback raises", _feedback_raises, (F.PLUGIN_EXCEPTION,), _both_safe),
    FaultCase("feedback returns NaN", _feedback_nan, (F.PLUGIN_NONFINITE,), _both_safe),
    FaultCase("NaN target pose", _target_pose_nan, (F.PLUGIN_NONFINITE,), _both_safe),
    FaultCase("NaN slave reading", _slave_reading_nan, (F.PLUGIN_NONFINITE,), _both_safe),
    FaultCase("slave ejected (overspeed)", _ejection, (F.SLAVE_OVERSPEED,), _slave_holds),
    # no fault record: the handshake holds the forged records (detection is the first one held) while the real
    # master's samples keep moving the slave
    FaultCase("forged incarnation", _forged_incarnation, (), _forged_held, ends_safe=_forged_ends_safe),
    # operator side (each within 20 ms)
    # the torque goes into a joint that does not move: the jam detector's still-joint timer (10 ms) catches it
    FaultCase("jammed exoskeleton joint", _exo_jam, (F.JAM_TORQUE_MISMATCH, F.JAM_STALL), _both_safe,
              budget_ms=20.0),
    FaultCase("sensor glitch (impossible jump)", _sensor_glitch, (F.SENSOR_VELOCITY, F.SENSOR_RANGE), _both_safe,
              budget_ms=20.0),
    FaultCase("CAN error frames", _can_error_frames, (F.DEVICE_FAULT,), _both_safe, budget_ms=20.0,
              master="aimech", master_config=_aimech_config),
    FaultCase("malformed CAN replies", _malformed_replies, (F.DEVICE_FAULT,), _both_safe, budget_ms=20.0,
              master="aimech", master_config=_aimech_config),
    FaultCase("motor over-temperature (host check)", _motor_hot, (F.DEVICE_FAULT,), _both_safe, budget_ms=20.0,
              master="aimech", master_config=_aimech_config),
)

# issue 35's operator-safety rows (runaway strategy -> master_overspeed, a full disk -> recording_failed), defined
# in their own module
from exoframe.experiments.faults_operator import rows as _operator_rows  # noqa: E402

CASES = CASES + _operator_rows(FaultCase, _aimech_config)


# ---- running -------------------------------------------------------------------------------------------
def run_case(profile, case: FaultCase, rate_hz: float = 500.0, t_inject_s: float | None = None,
             duration_s: float | None = None, options=None) -> dict:
    """Run one case; return ``{"fault", "detected_after_ms", "safe_after_ms", "outcome", "detail",
    "master_torque_step_nm"}`` (the last None unless the case watches the torque).

    Times are measured on the session clock from the injection tick; None when it never happened.
    """
    from exoframe.exceptions import PluginError
    from exoframe.runtime import RunOptions, build_session

    if case.runner is not None:
        return case.runner(profile, case)

    opts = options or RunOptions(duration_s=duration_s or case.duration_s, rate_hz=rate_hz, record=False,
                                 master=case.master,
                                 master_config=case.master_config() if case.master_config else None)
    try:
        sess = build_session(profile, opts)
    except PluginError as err:
        if case.master is None:
            raise
        return {"fault": case.name, "detected_after_ms": None, "safe_after_ms": None,
                "outcome": f"skipped ({err})", "detail": f"needs the {case.master} master plugin"}
    dt = sess.clock.dt_s
    t_inject_s = case.t_inject_s if t_inject_s is None else t_inject_s
    st = {"t_inj": None, "detected": None, "safe": None, "ctx": {}, "n0": 0, "prev_t": None,
          "max_step": 0.0, "q_prev": None}

    def new_codes(s) -> list:
        entries = s.faults_master.entries + s.faults_slave.entries
        return [f for f in entries if st["t_inj"] is not None and f.t_s >= st["t_inj"] - 1e-12 and f.code != F.RESET]

    def before_tick(s, i, t):
        # judge the state the previous tick left (time t - dt)
        if st["t_inj"] is not None and st["prev_t"] is not None:
            tp = st["prev_t"]
            if st["detected"] is None:
                hits = [f for f in new_codes(s) if (not case.codes or f.code in case.codes)]
                if hits:
                    st["detected"] = min(f.t_s for f in hits)
                    st["hit"] = min(hits, key=lambda f: f.t_s)
                elif not case.codes and case.safe(s):
                    st["detected"] = tp
            if st["safe"] is None and case.safe(s):
                st["safe"] = tp
            q = s.slave.q_cmd
            if st["q_prev"] is not None:
                st["max_step"] = max(st["max_step"], float(np.abs(q - st["q_prev"]).max()))
            st["q_prev"] = q.copy()
        if st["t_inj"] is None and t >= t_inject_s - 1e-12:
            st["t_inj"] = t
            case.inject(s, t, st["ctx"])
        elif st["t_inj"] is not None and case.each_tick is not None:
            case.each_tick(s, t, st["ctx"])
        st["prev_t"] = t

    sess.run(before_tick=before_tick)
    t0 = st["t_inj"]
    det = None if st["detected"] is None else max(0.0, (st["detected"] - t0) * 1e3)
    safe = None if st["safe"] is None else max(0.0, (st["safe"] - t0) * 1e3)
    other = sorted({f.code for f in new_codes(sess)} - set(case.codes))
    # the slave command never jumps, whatever happened: largest per-tick change of the shaped target
    jump_ok = st["max_step"] <= 2.0 * dt + 1e-9  # |dq| <= 2 rad/s (the joint speed cap is 120 deg/s)
    if det is None:
        outcome = "NOT DETECTED"
    elif safe is None:
        outcome = "detected, safe state NOT reached"
    elif det + 0.0 > case.budget_ms or safe > case.budget_ms:
        outcome = f"late (budget {case.budget_ms:g} ms)"
    else:
        outcome = "ok"
    if case.ends_safe is not None and not case.ends_safe(sess):
        outcome += "; NOT safe at the end of the run"
    if not jump_ok:
        outcome += f"; slave target stepped {st['max_step']:.4f} rad in one tick"
    detail = f"tick {dt * 1e3:g} ms"
    if "row_detail" in st["ctx"]:
        detail += "; " + st["ctx"]["row_detail"]()
    if st.get("hit") is not None:
        detail += f"; by {st['hit'].source}: {st['hit'].message}"
    if other:
        detail += f"; also: {', '.join(other)}"
    if "tau_step" in st["ctx"]:
        detail += f"; largest master torque step {st['ctx']['tau_step']:.2f} N m"
    code = getattr(sess.master.device, "fault_message", "")
    if case.master is not None and code:
        detail += f"; device: {code}"
    return {"fault": case.name, "detected_after_ms": det, "safe_after_ms": safe, "outcome": outcome,
            "detail": detail, "master_torque_step_nm": st["ctx"].get("tau_step")}


def run_faults_experiment(profile, rate_hz: float = 500.0, names: list[str] | None = None) -> list[dict]:
    """Every case (or those whose name contains one of ``names``), one row each."""
    from exoframe.progress import over

    cases = [c for c in CASES if not names or any(n.lower() in c.name.lower() for n in names)]
    return [run_case(profile, case, rate_hz=rate_hz) for case in over(cases, "faults", lambda c: c.name)]


def format_table(rows: list[dict]) -> str:
    """The rows as a fixed-width table."""
    def ms(x):
        return "-" if x is None else f"{x:.1f}"

    lines = [f"{'fault':28s} {'detected (ms)':>13s} {'safe (ms)':>10s}  outcome"]
    for r in rows:
        lines.append(f"{r['fault']:28s} {ms(r['detected_after_ms']):>13s} {ms(r['safe_after_ms']):>10s}  "
                     f"{r['outcome']}")
    return "\n".join(lines)

