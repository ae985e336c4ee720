"""The slave station: MasterSample → mapping (eq. 5 + IK) → safety filter → robot; robot → SlaveReport.

The slave only moves while fresh, engaged, fault-free samples arrive; otherwise it holds. Each (re-)engage
re-latches the mapping's reference and resets the motion filter to the robot's measured state, so a clutch or
a reconnect never becomes a jump.

What the station refuses (a fault; the slave holds its last commanded posture, the report's fault flag puts
the master in its safe torque):

* a mapping result with a NaN / inf joint target, target pose (``target_pos_m``, ``target_quat_xyzw``) or
  residual;
* a target out of reach: not ``reached`` with a position residual above :data:`UNREACHED_RESIDUAL_M` for
  :data:`UNREACHED_TIME_S` in a row. A not-reached tick with a smaller residual is a normal partial step of a
  warm-started IK (or a joint clipped at its limit) and moves the slave as usual;
* a robot reading with a NaN / inf ``q_rad``, ``dq_rad_s``, ``ee_pos_m`` or ``ee_quat_xyzw`` (the wrench may be
  NaN: not estimated). The last finite reading is kept in the state, so nothing downstream (filter, report,
  trace) sees the bad one; on the first read (:meth:`SlaveStation.start`) it is a
  :class:`~exoframe.exceptions.StartupError` naming the plugin.
"""

from __future__ import annotations

import math

import numpy as np

from exoframe._kernels.common import entry, float64_shaped
from exoframe._kernels.passivity import S_TFLY as _PAS_TFLY
from exoframe._kernels.slave_station import accept_reading, first_nonfinite, wrench_to_master
from exoframe.exceptions import ExoframeError, StartupError
from exoframe.kinds.mapping import MappingResult
from exoframe.kinds.slave import SlaveState
from exoframe.messages import (
    FLAG_ENGAGED,
    FLAG_ESTOP,
    FLAG_FAULT,
    FLAG_FEEDBACK_VALID,
    FLAG_HOLDING,
    FLAG_REACHED,
    MasterSample,
    SlaveReport,
)
from exoframe.runtime.parts import SlaveParts, StationIO
from exoframe.safety import faults as F
from exoframe.safety.contact_reflex import ContactReflex
from exoframe.safety.link_faults import only_link_faults_latched

#: external force above which the slave counts as in contact (jam detection pauses), N
CONTACT_FORCE_N = 2.0
#: a target counts as out of reach when the mapping has not reached it and its position residual is above this, m
UNREACHED_RESIDUAL_M = 0.05
#: an out-of-reach target for this long in a row is a fault (shorter: a transient the IK closes), s
UNREACHED_TIME_S = 0.1
#: fault code of a target out of reach
MAPPING_UNREACHED = "mapping_target_unreached"

#: the fields packed, in this order, in the station's reading and result buffers (each checked in one call)
_READING_FIELDS = ("q_rad", "dq_rad_s", "ee_pos_m", "ee_quat_xyzw")
_RESULT_FIELDS = ("q_rad", "dq_rad_s", "target_pos_m", "target_quat_xyzw")


def _packed(n: int) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """One float64 buffer (2n + 7,) and its views (n,), (n,), (3,), (4,): joints, joint rates, a position and a
    quaternion (initialised to the identity)."""
    buf = np.zeros(2 * n + 7)
    buf[-1] = 1.0
    return buf, (buf[:n], buf[n:2 * n], buf[2 * n:2 * n + 3], buf[2 * n + 3:])


def _field_at(index: int, n: int, names: tuple[str, ...]) -> str:
    """The name of the packed field holding entry ``index`` of a :func:`_packed` buffer."""
    for name, end in zip(names, (n, 2 * n, 2 * n + 3, 2 * n + 7)):
        if index < end:
            return name
    return names[-1]

#: the start-in-contact thresholds at the latch: a penetration of the scene deeper than this, m (a simulated
#: slave's clearance capability), or a measured contact force above this, N (a fifth of the contact experiment's
#: sustained press; well above a resting gripper's sensor noise)
START_PENETRATION_M = 0.001
START_CONTACT_N = 5.0


class _NoLatch(ExoframeError):
    """The latch was refused (``start_in_contact``): the station holds."""


STAGES = ("slave_map", "slave_filter", "slave_command", "physics", "slave_read")
_M3 = (3, 3)


class SlaveStation:
    """One slave station. ``tick(t)`` runs one period.

    The robot and the mapping fill the station's :class:`~exoframe.kinds.slave.SlaveState` and
    :class:`~exoframe.kinds.mapping.MappingResult` in place (they cannot rebind their arrays); no memory is
    shared between the records here (each record's arrays are views of its own packed buffer).

    Args:
        parts: the robot (already started), the mapping and the slave-side safety layer
            (:class:`~exoframe.runtime.parts.SlaveParts`).
        io: the link end (a :class:`~exoframe.link.base.SlaveLinkEnd`), fault log, e-stop, session id and
            tick period (:class:`~exoframe.runtime.parts.StationIO`).
    """

    def __init__(self, parts: SlaveParts, io: StationIO) -> None:
        from exoframe.safety.watchdog import Watchdog

        self.slave, self.mapping, self.link, self.dt = parts.slave, parts.mapping, io.link, io.dt_s
        self._compute_ns = io.compute_ns  # the stage timers' clock (wall, or CPU time on the sim clock)
        self.faults, self.estop, self.filter = io.faults, io.estop, parts.motion_filter
        session_id = io.session_id
        n = self.slave.n_dof
        self.n = n
        # the reading and the mapping's result each live in one packed buffer (the records' arrays are views
        # of it), so each is checked finite in one compiled call per tick
        self._reading, (q, dq, pos, quat) = _packed(n)
        self.state = SlaveState(n, q_rad=q, dq_rad_s=dq, ee_pos_m=pos, ee_quat_xyzw=quat)
        self._last_reading = self._reading.copy()  # the last finite reading, restored over a non-finite one
        self._result_buf, (q, dq, pos, quat) = _packed(n)
        self.result = MappingResult(n, q_rad=q, dq_rad_s=dq, target_pos_m=pos, target_quat_xyzw=quat)
        self.sample = MasterSample()
        self.report = SlaveReport()
        self.report.session_id = session_id
        self.report.n_dof = n
        self.session_id = session_id
        self.q_cmd = np.zeros(n)
        self.dq_cmd = np.zeros(n)
        self.watchdog = Watchdog(parts.sample_timeout_s)
        self.reports_wrench = parts.reports_wrench
        # per-stage time, ns: Python ints (adding to a numpy element costs ~0.4 us, to a list entry ~0.1)
        self.stage_ns = [0] * len(STAGES)
        self.latched = False
        self.holding = True
        self.samples_received = 0
        self.link_lost = False
        self.rejected_session = 0
        self.rejected_old = 0  # duplicated or out-of-order samples (sequence number not increasing)
        self.last_seq = 0
        # header values kept as Python ints/floats and written with one stamp() per report
        self._rep_seq = 0
        self._echo_seq, self._echo_t = 0, 0.0  # the newest accepted sample's seq and send time
        self._sample_flags = 0  # the newest accepted sample's flags (0 after a dropped one)
        self.jam = parts.jam  # JamDetector on the slave joints (commanded vs measured), or None
        # the contact reflex on the measured wrench: every slave that reports one has it (safety layer)
        self.reflex = (parts.contact_reflex or ContactReflex()) if self.reports_wrench else None
        self._reflexed = False  # the reflex fault is latched (its message is not rebuilt every tick)
        # called on the records' own arrays (a plugin cannot replace one) and on the mapping's R_ms, which
        # tick() checks first (exoframe._kernels.common.entry)
        self._wrench_to_master = entry(wrench_to_master)
        self._first_nonfinite = entry(first_nonfinite)
        self._accept_reading = entry(accept_reading)
        self._unreached_since = math.inf  # when the target went out of reach, s (inf: in reach)
        # the passivity layer's slave port (observer + controller) on the received reference, before the mapping
        from exoframe.control.passivity import SlavePassivity

        pc = parts.passivity
        self.passivity = SlavePassivity(self.dt, pc.enabled, pc.free_force_n, pc.relax_s, pc.bounce_damping_s,
                                        pc.bounce_window_s) if pc is not None else SlavePassivity(self.dt)
        # the bounce governor reads the slave's measured end-effector (the state's own array, read in place) and
        # takes it into the master frame through the mapping's rotation and scale (identity / 1 without them)
        r_ms = getattr(self.mapping, "R_ms", None)
        self.passivity.attach_slave(self.state.ee_pos_m, r_ms if float64_shaped(_M3, r_ms) else np.eye(3),
                                    float(getattr(self.mapping, "scale", 1.0) or 1.0))
        self._pas_state = self.passivity.state
        from exoframe.control.contact_rate import ContactRate
        from exoframe.kinds import ReportsClearance, ReportsContactNormal, has_capability

        # in contact the command's end-effector rate along the contact normal (or all its linear rate) is taken
        # out: motion shaping, so on with the passivity layer's controllers off too
        normal_into = (self.slave.contact_normal_into if has_capability(self.slave, ReportsContactNormal)
                       else None)
        self.contact_rate = ContactRate(getattr(self.filter, "kin", None), self.n, parts.contact_rate_removal,
                                        normal_into, parts.surface_normal,
                                        getattr(self.filter, "dq_max", self.slave.dq_max_rad_s))
        self._pas_raw_ok = False  # the sample's pose is still the raw one received (no apply since)
        from exoframe.safety.slave_overspeed import SlaveOverspeed

        # the robot's clearance to its scene (a simulated slave's capability): read at start and at every latch
        self._clearance = self.slave.clearance_m if has_capability(self.slave, ReportsClearance) else None
        self.latch_clearance_m: float | None = None

        self.overspeed = SlaveOverspeed(self.slave.dq_max_rad_s)
        self._overspeed_faulted = False

    @property
    def sample_t_s(self) -> float:
        """The master's send time (s, master clock) of the newest accepted sample: the one the target is mapped
        from."""
        return self._echo_t

    def start(self, t_s: float) -> None:
        """Read the robot, reset the motion filter and command to its measured posture, arm the watchdog at ``t_s``
        (s).

        Raises:
            StartupError: the first reading is not finite (naming the plugin and the field).
        """
        self.slave.read(self.state)
        bad = self._accept_reading(self._reading, self._last_reading)
        if bad >= 0:
            raise StartupError(f"slave:{self.slave.plugin_name}: the first read() gave a non-finite "
                               f"{_field_at(bad, self.n, _READING_FIELDS)}; allowed: finite joint positions (q_rad), "
                               "velocities (dq_rad_s) and end-effector pose (ee_pos_m, ee_quat_xyzw); the wrench may "
                               "be NaN")
        self.filter.reset(self.state.q_rad)
        self.q_cmd[:] = self.state.q_rad
        self.watchdog.arm(t_s)
        self._check_start_contact(t_s)

    def _check_start_contact(self, t: float) -> bool:
        """At start and at a latch: True (and a ``start_in_contact`` fault) when the robot is in contact beyond
        :data:`START_CONTACT_N` or, with the clearance capability, penetrates its scene deeper than
        :data:`START_PENETRATION_M`; the station then never engages (the fault holds it)."""
        c = None
        if self._clearance is not None:
            try:
                c = float(self._clearance())
            except Exception as err:  # a plugin that raises is a fault, as any other call
                self._plugin_fault(t, "clearance_m", err)
                return True
            self.latch_clearance_m = c if math.isfinite(c) else None
        f = self.state.wrench_n[:3]
        f_n = math.sqrt(float(f @ f)) if self.reports_wrench and np.isfinite(f).all() else 0.0
        deep = c is not None and c < -START_PENETRATION_M
        if deep or f_n > START_CONTACT_N:
            what = f"penetrates its scene by {-c * 1e3:.1f} mm" if deep else f"is in contact at {f_n:.1f} N"
            self._fault(t, "start_in_contact", F.START_IN_CONTACT,
                        f"the slave {what} (allowed at the latch: {START_PENETRATION_M * 1e3:g} mm, "
                        f"{START_CONTACT_N:g} N); it does not engage; move the operator or the scene clear")
            return True
        return False

    def _fault(self, t: float, source: str, code: str, message: str) -> None:
        self.faults.raise_fault(t, source, code, message)

    def _plugin_fault(self, t: float, call: str, err: Exception) -> None:
        self._fault(t, f"slave:{self.slave.plugin_name}", F.PLUGIN_EXCEPTION,
                    f"{call}(): {type(err).__name__}: {err}")

    def _in_contact(self) -> bool:
        """True while the robot reports an external force above ``CONTACT_FORCE_N``."""
        if not self.reports_wrench:
            return False
        fx, fy, fz, _, _, _ = self.state.wrench_n.tolist()  # Python floats: cheaper than numpy scalar maths
        return fx * fx + fy * fy + fz * fz > CONTACT_FORCE_N * CONTACT_FORCE_N  # NaN compares False

    def _hold(self) -> None:
        if not self.holding:
            self.slave.hold()
            self.holding = True
            if self.jam is not None:
                self.jam.reset()
        self.latched = False
        self._unreached_since = math.inf

    def tick(self, t: float) -> None:
        """One slave tick at ``t`` (s): take the latest sample, map and filter it, drive the robot, send the report."""
        ns = self._compute_ns
        st = self.stage_ns
        t0 = ns()
        smp = self.sample
        fresh = self.link.poll_sample(smp, t)
        if fresh:
            session_id, seq, t_send, _, _, sflags = smp.header()
            if session_id != self.session_id:
                self.rejected_session += 1
            elif seq <= self.last_seq and (seq >> 32) == (self.last_seq >> 32):
                # a duplicate or an out-of-order sample of the same sender run (a sequence number carries
                # the sender's incarnation in its upper 32 bits): dropped (it never moves the robot),
                # recorded; the slave holds until in-order samples resume, then re-latches. A sample of
                # another incarnation reaches the station only after the link adopted that incarnation
                # (exoframe.link.health's handshake), and incarnations are random, so it may be lower.
                self.rejected_old += 1
                self._fault(t, "link", F.LINK_OUT_OF_ORDER,
                            f"sample seq {seq} after seq {self.last_seq}: dropped")
                self.link_lost = True
                self._sample_flags = 0
            else:
                self.last_seq = seq
                self.watchdog.feed(t)
                self.samples_received += 1
                self._echo_seq, self._echo_t = seq, t_send
                self._sample_flags = sflags
                if sflags & FLAG_ESTOP and self.estop.trigger("link", t):
                    self._fault(t, "estop:link", F.ESTOP, "e-stop received from the master station")
        sflags = self._sample_flags
        stale = self.watchdog.expired(t)
        if not stale and self.link_lost and only_link_faults_latched(self.faults):
            # the master is back: recorded reset; the mapping re-latches below (no jump)
            self.faults.reset("master samples fresh again after link loss", t, source="watchdog")
            self.link_lost = False
        if stale and self.samples_received and not self.faults.active:
            self.link_lost = True
            self._fault(t, "watchdog", F.WATCHDOG_MASTER_STALE,
                        f"no master sample for {self.watchdog.age_s(t) * 1e3:.1f} ms; slave holds")
        go = (self.samples_received > 0 and not stale and (sflags & FLAG_ENGAGED)
              and not (sflags & (FLAG_FAULT | FLAG_ESTOP)) and not self.faults.active and not self.estop.active)
        res = self.result
        if go:
            try:
                if not self.latched and self._check_start_contact(t):
                    raise _NoLatch
                if not self.latched:
                    self.mapping.reset(smp, self.state)
                    self.filter.reset(self.state.q_rad)
                    self.passivity.reset()
                    self.latched = True
                # time-domain passivity, slave port: the reference yields along the force by exactly the excess
                en = smp.energy_j
                self.passivity.apply(smp.ee_pos_m, fresh or not self._pas_raw_ok, self.report.wrench_n, en[2], en[0])
                self._pas_raw_ok = True
                self.mapping.map(smp, self.state, res)
                bad = self._first_nonfinite(self._result_buf)
                r_m = res.residual_m
                finite = bad < 0 and math.isfinite(r_m) and math.isfinite(res.residual_rad)
            except _NoLatch:
                go = False
            except Exception as err:
                self._fault(t, f"mapping:{self.mapping.plugin_name}", F.PLUGIN_EXCEPTION,
                            f"{type(err).__name__}: {err}")
                go = False
            if go and not finite:  # NaN/Inf anywhere in the joint target, the target pose or the residuals
                what = _field_at(bad, self.n, _RESULT_FIELDS) if bad >= 0 else "residual (residual_m, residual_rad)"
                self._fault(t, f"mapping:{self.mapping.plugin_name}", F.PLUGIN_NONFINITE,
                            f"mapping returned a non-finite {what}; slave holds")
                go = False
            if go and not res.reached and r_m > UNREACHED_RESIDUAL_M:
                if self._unreached_since == math.inf:
                    self._unreached_since = t
                elif t - self._unreached_since >= UNREACHED_TIME_S:
                    self._fault(t, f"mapping:{self.mapping.plugin_name}", MAPPING_UNREACHED,
                                f"target out of reach: position residual {r_m * 1e3:.0f} mm > "
                                f"{UNREACHED_RESIDUAL_M * 1e3:g} mm for {(t - self._unreached_since) * 1e3:.0f} ms; "
                                "slave holds")
                    go = False
            elif go:
                self._unreached_since = math.inf
        t1 = ns()
        st[0] += t1 - t0
        if go:
            self.filter.apply(res.q_rad, self.q_cmd, self.dq_cmd)
            if self.contact_rate.active and self._pas_state[_PAS_TFLY] == 0.0:  # in contact this tick
                self.contact_rate.apply(self.state.q_rad, self.dq_cmd)
            if self.jam is not None and self._in_contact():
                self.jam.reset()  # a joint held back by a contact it reports is not jammed
            elif self.jam is not None and self.jam.update(t, self.state.q_rad, self.state.dq_rad_s, self.q_cmd, None):
                j = self.jam.joint
                self._fault(t, "jam", F.JAM_STALL, f"slave joint {self.slave.joint_names[j]} does not follow its "
                            f"command (error {abs(self.q_cmd[j] - self.state.q_rad[j]):.3f} rad, not moving)")
            t2 = ns()
            st[1] += t2 - t1
            try:
                self.slave.command(self.q_cmd, self.dq_cmd)
            except Exception as err:  # a robot plugin that raises is a fault (the slave holds next tick)
                self._plugin_fault(t, "command", err)
            self.holding = False
        else:
            t2 = ns()
            self._hold()
            self._pas_raw_ok = False
        t3 = ns()
        st[2] += t3 - t2
        try:
            self.slave.step()
        except Exception as err:
            self._plugin_fault(t, "step", err)
        t4 = ns()
        st[3] += t4 - t3
        try:
            self.slave.read(self.state)
        except Exception as err:  # the state keeps the last values read
            self._plugin_fault(t, "read", err)
        bad = self._accept_reading(self._reading, self._last_reading)
        if bad >= 0:  # the last finite reading is back in the state; the slave holds from the next tick
            self._fault(t, f"slave:{self.slave.plugin_name}", F.PLUGIN_NONFINITE,
                        f"read(): non-finite {_field_at(bad, self.n, _READING_FIELDS)}; the last finite reading is "
                        "kept, slave holds")
        j = self.overspeed.check(self.state.dq_rad_s)
        if j >= 0:
            if not (self._overspeed_faulted and self.faults.active):
                self._fault(t, "slave_overspeed", F.SLAVE_OVERSPEED,
                            f"slave joint {self.slave.joint_names[j]} measured at {self.state.dq_rad_s[j]:.2f} rad/s, "
                            f"above its limit {self.slave.dq_max_rad_s[j]:.3f} rad/s + {self.overspeed.margin:.0%}; "
                            "slave holds")
                self._overspeed_faulted = True
            self.holding = False
            self._hold()
        if self.reflex is not None and self.reflex.check(self.state.wrench_n):
            if not (self._reflexed and self.faults.active):
                self._fault(t, "contact_reflex", F.CONTACT_REFLEX, self.reflex.message())
                self._reflexed = True
            self.holding = False
            self._hold()  # stop pushing now: hold at the measured pose (re-taken while the force stays high)
        rep = self.report
        s = self.state
        rep.q_rad[: self.n] = s.q_rad
        rep.ee_pos_m[:] = s.ee_pos_m
        rep.ee_quat_xyzw[:] = s.ee_quat_xyzw
        rep.target_pos_m[:] = res.target_pos_m
        rep.energy_j[:] = self._pas_state[:2]  # E_in,S, E_out,S
        flags = 0
        # expressed in the master's base frame with the mapping's own rotation (R_ms^T F, R_ms^T M)
        # (a slave without the wrench capability leaves the report's wrench at its initial zeros); R_ms is
        # the mapping's own attribute, so its dtype and shape are checked before the entry call
        if (self.reports_wrench and float64_shaped(_M3, self.mapping.R_ms)
                and self._wrench_to_master(self.mapping.R_ms, s.wrench_n, rep.wrench_n)):
            flags |= FLAG_FEEDBACK_VALID
        if self.holding:
            flags |= FLAG_HOLDING
        if res.reached:
            flags |= FLAG_REACHED
        if self.faults.active:
            flags |= FLAG_FAULT
        if self.estop.active:
            flags |= FLAG_ESTOP
        self._rep_seq += 1
        rep.stamp(self._rep_seq, t, self._echo_seq, self._echo_t, flags, s.fault_code)
        self.link.send_report(rep, t)
        st[4] += ns() - t4

    def shutdown(self) -> None:
        """Hold and close the robot; never raises."""
        for fn in (self.slave.hold, self.slave.close):
            try:
                fn()
            except Exception:
                pass
