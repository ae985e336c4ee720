"""The master station: device → exo model → MasterSample; SlaveReport → feedback → eq. (16) → envelope → device.

Everything per tick works on arrays allocated here in ``__init__``. Faults (sensor, plugin exception,
non-finite plugin output, stale reports, e-stop, slave fault) drive the station to its safe state: zero torque
plus damping (and gravity compensation when only feedback is lost), via the safety envelope, which every
torque passes whatever the plugins.
"""

from __future__ import annotations

import numpy as np

from exoframe._kernels.common import entry
from exoframe.control.force_reference import feedback_inputs
from exoframe.control.impedance import impedance_torque_into
from exoframe.kinds.feedback import FeedbackInput, FeedbackOutput
from exoframe.kinds.master import MasterState
from exoframe.messages import FLAG_ENGAGED, FLAG_ESTOP, FLAG_FAULT, FLAG_FEEDBACK_VALID, MasterSample, SlaveReport
from exoframe.runtime.end_to_end import round_trip_percentiles
from exoframe.runtime.parts import MasterParts, StationIO
from exoframe.safety import faults as F
from exoframe.safety.link_faults import only_link_faults_latched

# stage indices for per-stage timing
STAGES = ("master_read", "master_model", "master_feedback", "master_control", "master_write")
#: the haptic round-trip histogram's bin (round trips are rounded to it), s, and its bins (range 0-1 s)
ROUND_TRIP_BIN_S = 1e-5
ROUND_TRIP_BINS = 100_000


class MasterStation:
    """One master station. ``tick(t)`` runs one control period.

    Args:
        profile: the operator's profile (gains, lambda_f).
        parts: the device, exo model, feedback strategy and master-side safety layer
            (:class:`~exoframe.runtime.parts.MasterParts`).
        io: the link end (a :class:`~exoframe.link.base.MasterLinkEnd`), fault log, e-stop, session id and
            tick period (:class:`~exoframe.runtime.parts.StationIO`).
    """

    def __init__(self, profile, parts: MasterParts, io: StationIO) -> None:
        from exoframe.safety.watchdog import Watchdog

        exo = parts.exo
        self.profile, self.device, self.exo, self.feedback, self.link = (profile, parts.device, exo, parts.feedback,
                                                                          io.link)
        self.dt = io.dt_s
        self._compute_ns = io.compute_ns  # the stage timers' clock (wall, or CPU time on the sim clock)
        self.faults, self.estop, self.envelope, self.sensor_check = (io.faults, io.estop, parts.envelope,
                                                                     parts.sensor_check)
        self.arm_tracker = parts.arm_tracker
        self.jam = parts.jam  # JamDetector on the exoskeleton joints, or None
        self.senses_torque = parts.senses_torque
        self._tau_prev = np.zeros(7)  # what the motors were asked last tick (the model's prediction)
        self.sample = MasterSample()
        self.sample.session_id = io.session_id
        self.report = SlaveReport()
        # header values kept as Python ints/floats and written with one stamp() per sample
        self._seq = 0
        self._echo_seq, self._echo_t = 0, 0.0  # the newest report's seq and send time, echoed back
        self._report_flags = 0  # the newest report's flags
        # The one place the master's records share memory (no per-tick copies; a plugin cannot rebind a
        # record's array, so these stay shared):
        #   sample.q_rad         = state.q_rad         = fin.q_h_rad = fin.q_d0_rad  (q_d0 measured, eq. 8)
        #   sample.dq_rad_s      = state.dq_rad_s      = fin.dq_h_rad_s = fin.dq_d0_rad_s
        #   sample.arm_lengths_m = state.arm_lengths_m
        #   exo.jac_p = fin.jac_p,  exo.ee_pos_m = fin.p_act_m
        # The device reads straight into the outgoing sample, which is sent only after the reading passed
        # the sensor check.
        smp = self.sample
        self.state = MasterState(q_rad=smp.q_rad, dq_rad_s=smp.dq_rad_s, arm_lengths_m=smp.arm_lengths_m)
        self.state.arm_lengths_m.fill(np.nan)  # not sensed until the device says otherwise
        q, dq = self.state.q_rad, self.state.dq_rad_s
        self.fin = FeedbackInput(q_h_rad=q, q_d0_rad=q, dq_h_rad_s=dq, dq_d0_rad_s=dq, jac_p=exo.jac_p,
                                 p_act_m=exo.ee_pos_m)
        self.fout = FeedbackOutput()
        # called on the records' own arrays only (a plugin cannot replace one): no per-call type resolution
        # (exoframe._kernels.common.entry)
        self._feedback_inputs = entry(feedback_inputs)
        self._impedance = entry(impedance_torque_into)
        self.kp = np.array(profile.gains.kp_nm_per_rad, dtype=float)
        self.kd = np.array(profile.gains.kd_nm_s_per_rad, dtype=float)
        self.lambda_f = float(profile.teleop.lambda_f)
        self.tau_raw = np.zeros(7)
        self.tau_cmd = np.zeros(7)
        #: the optional friction feed-forward (exoframe.control.friction_ff), added before the envelope
        self.friction_ff = None
        # the passivity layer's master port (observer + controller), placed here so no strategy skips it
        from exoframe.control.passivity import MasterPassivity

        self.passivity = MasterPassivity(self.dt, profile.safety.passivity.enabled)
        self._pas_state = self.passivity.state
        self._rep_energy = self.report.energy_j  # [E_in,S, E_out,S] as the slave last reported
        # the command path's hand-pose filter (exoframe.control.command_filter): the sent pose only
        from exoframe.control.command_filter import CommandFilter

        self.command_filter = CommandFilter(self.dt, profile.teleop.command_filter_tau_s)
        self.sample.energy_j[2] = self.lambda_f if getattr(parts.feedback, "reflects_force", True) else 0.0
        # the last reading the sensor check accepted: a rejected reading feeds no torque, the safe torque
        # included. Its damping uses the last accepted speed (copied here on accepted ticks only); its gravity
        # compensation the exo model, which holds the last accepted posture (exo.update() runs only on
        # accepted readings, so exo.gravity_nm is G(q_ok) and q_ok needs no second copy)
        self.dq_ok_rad_s = np.zeros(7)
        self._dq_read = self.state.dq_rad_s  # the reading's array, bound once (the record's is fixed)
        self.have_ok = False
        self.report_watchdog = Watchdog(parts.report_timeout_s)
        # per-stage time, ns: Python ints (adding to a numpy element costs ~0.4 us, to a list entry ~0.1)
        self.stage_ns = [0] * len(STAGES)
        self.engaged = False
        self._latch_p0 = False
        self.safe = False
        self.slave_faulted = False
        self.feedback_ok = False
        self.envelope_status = 0
        self.reports_received = 0
        # haptic round trip: from a sample's send time to the tick whose torque uses the report answering it
        # (the report echoes that sample's send time), counted into a histogram preallocated here (bounded
        # memory for any run length); Python ints, as stage_ns, since a numpy element += costs ~4x more
        self.round_trip_hist = [0] * ROUND_TRIP_BINS
        self.round_trip_over = 0  # round trips outside 0 .. ROUND_TRIP_BINS bins
        self._rt_per_bin = 1.0 / ROUND_TRIP_BIN_S
        self._rt_seq = 0  # the sample whose answer was counted last (a repeated answer is not a new round trip)
        self.link_lost = False
        self.events: list[tuple] = []  # (t_s, kind, ...) non-fault events, e.g. live arm-length updates
        self._device_events = None
        self._n_device_events = 0
        self.t = 0.0

    # ------------------------------------------------------------------------------------------------
    def start(self, t_s: float) -> None:
        """Start the device, arm the SlaveReport watchdog at ``t_s`` (s) and reset the feedback strategy."""
        self.device.start()
        # a device's own warnings (e.g. the AIMech CAN error-frame rate), copied into events as they appear
        self._device_events = getattr(self.device, "events", None)
        self._n_device_events = 0
        self.report_watchdog.arm(t_s)
        self.feedback.reset()

    def engage(self) -> None:
        """Turn teleoperation on (clutch pressed): the next sample carries ENGAGED; p_0 is latched."""
        self.engaged = True
        self._latch_p0 = True

    def disengage(self) -> None:
        """Clutch released: the slave holds and re-latches on the next engage."""
        self.engaged = False

    def _fault(self, t: float, source: str, code: str, message: str) -> None:
        self.faults.raise_fault(t, source, code, message)

    def tick(self, t: float) -> None:
        """One master period at station time ``t`` (s)."""
        ns = self._compute_ns
        st = self.stage_ns
        self.t = t
        t0 = ns()
        state = self.state
        try:
            self.device.read(t, state)
        except Exception as err:  # a device that raises is a fault, never a crash with motors on
            self._fault(t, f"master:{self.device.plugin_name}", F.PLUGIN_EXCEPTION,
                        f"read(): {type(err).__name__}: {err}")
        if state.estop:
            if self.estop.trigger("hardware", t):
                self._fault(t, "estop:hardware", F.ESTOP, "hardware e-stop pressed")
        if state.fault_code:
            self._fault(t, f"master:{self.device.plugin_name}", F.DEVICE_FAULT, f"device fault code {state.fault_code}")
        dev_events = self._device_events
        if dev_events is not None and len(dev_events) > self._n_device_events:  # rare: a device warning
            self.events.extend(dev_events[self._n_device_events:])
            self._n_device_events = len(dev_events)
        code = self.sensor_check(state)
        if code:
            self._fault(t, "sensor_check", F.SENSOR_CODES.get(code, F.SENSOR_NONFINITE),
                        f"master reading rejected (check code {code}): q={np.array2string(state.q_rad, precision=3)}")
        t1 = ns()
        st[0] += t1 - t0

        # model: live arm length, FK + J + G --------------------------------------------------------
        exo = self.exo
        sensor_ok = code == 0
        if sensor_ok:
            self.dq_ok_rad_s[:] = self._dq_read
            self.have_ok = True
            if self.arm_tracker is not None and self.arm_tracker.update_from_lengths_m(state.arm_lengths_m):
                # rare (a person re-adjusting the slides): an event record, never a file write in the tick
                self.events.append((t, "arm_length", self.arm_tracker.upper_arm_mm, self.arm_tracker.forearm_mm))
            exo.update(state.q_rad, state.passive)
            if self.envelope.overspeed.check_record(self._dq_read):  # the measured speed, not the shaped torque
                self._fault(t, "overspeed", F.MASTER_OVERSPEED,
                            self.envelope.overspeed.describe(self._dq_read, self.exo.joint_names))
        smp = self.sample  # q, dq and arm lengths are already in it (shared memory with the state)
        smp.ee_pos_m[:] = exo.ee_pos_m
        smp.ee_quat_xyzw[:] = exo.ee_quat_xyzw
        if sensor_ok:  # the pose the slave is sent, low-passed (only accepted readings advance the filter)
            self.command_filter.apply(smp.ee_pos_m, smp.ee_quat_xyzw)
        flags = FLAG_ENGAGED if self.engaged else 0
        if self.estop.active:
            flags |= FLAG_ESTOP
        if self.faults.active:
            flags |= FLAG_FAULT
        self._seq += 1
        smp.stamp(self._seq, t, self._echo_seq, self._echo_t, flags)
        if sensor_ok:  # an invalid reading never reaches the slave
            self.link.send_sample(smp, t)
        t2 = ns()
        st[1] += t2 - t1

        # feedback ----------------------------------------------------------------------------------
        rep = self.report
        if self.link.poll_report(rep, t):
            self.report_watchdog.feed(t)
            self.reports_received += 1
            _, self._echo_seq, self._echo_t, answered_seq, answered_t, self._report_flags = rep.header()
            if answered_seq and answered_seq != self._rt_seq:
                # the first report answering our sample sent at answered_t: this tick's torque is computed from it
                self._rt_seq = answered_seq
                k = int((t - answered_t) * self._rt_per_bin + 0.5)
                if 0 <= k < ROUND_TRIP_BINS:
                    self.round_trip_hist[k] += 1
                else:
                    self.round_trip_over += 1
            if self._report_flags & FLAG_ESTOP and self.estop.trigger("link", t):
                self._fault(t, "estop:link", F.ESTOP, "e-stop received from the slave station")
        rep_flags = self._report_flags
        fresh = not self.report_watchdog.expired(t) and self.reports_received > 0
        # the slave's own fault is latched and recorded over there; here it is a condition: while the slave
        # says it is faulted the master holds gravity compensation without feedback, and it resumes when the
        # slave does (latching it here too would deadlock a restart: each side waiting for the other)
        self.slave_faulted = fresh and bool(rep_flags & FLAG_FAULT)
        if fresh and self.link_lost and only_link_faults_latched(self.faults):
            self.faults.reset("slave reports fresh again after link loss", t, source="watchdog")
            self.link_lost = False
            self.engage()  # re-latch p_0; the slave re-latches its mapping on its side
        if not fresh and self.feedback_ok:
            self.link_lost = True
            self._fault(t, "watchdog", F.WATCHDOG_SLAVE_STALE,
                        f"no slave report for {self.report_watchdog.age_s(t) * 1e3:.1f} ms; force feedback dropped")
        self.feedback_ok = fresh
        fin = self.fin  # q_h, q_d0, J_p and p_act alias the state and the model (see __init__)
        if self._latch_p0:
            fin.p_0_m[:] = exo.ee_pos_m
            fin.dp_0_m_s.fill(0.0)
            self._latch_p0 = False
        # F_ext arrives in the exo base frame (the slave station rotates it by R_ms^T)
        valid_wrench = bool(fresh and (rep_flags & FLAG_FEEDBACK_VALID) and self.engaged and not self.slave_faulted)
        self._feedback_inputs(exo.jac_p, state.dq_rad_s, fin.dp_act_m_s, rep.wrench_n, self.lambda_f, valid_wrench,
                        fin.f_ref_n)  # dp_act = J dq, F_ref = lambda_f F_ext (eq. 7)
        fin.feedback_ok = bool(valid_wrench)
        fout = self.fout
        try:
            self.feedback.compute(fin, fout)
        except Exception as err:
            self._fault(t, f"feedback:{self.feedback.plugin_name}", F.PLUGIN_EXCEPTION,
                        f"compute(): {type(err).__name__}: {err}")
        t3 = ns()
        st[2] += t3 - t2

        # control law (eq. 16) and the envelope ------------------------------------------------------
        if not self._impedance(exo.gravity_nm, self.kp, self.kd, fout.q_d_rad, state.q_rad, fout.dq_d_rad_s,
                               state.dq_rad_s, fout.tau_ff_nm, self.tau_raw):  # NaN/Inf anywhere
            self._fault(t, f"feedback:{self.feedback.plugin_name}", F.PLUGIN_NONFINITE,
                        "non-finite torque from the control law / strategy output")
        # time-domain passivity, master port: the feedback torque cut by exactly the observed excess
        e_s = self._rep_energy
        self.passivity.apply(self.tau_raw, exo.gravity_nm, state.dq_rad_s, e_s[0] - e_s[1])
        smp.energy_j[:2] = self._pas_state[:2]  # E_in,M, E_out,M: sent with the next sample
        if self.friction_ff is not None:
            self.friction_ff.add(state.dq_rad_s, self.tau_raw)
        own_stop = self.faults.active or self.estop.active
        self.safe = own_stop or self.slave_faulted
        if own_stop or not sensor_ok:
            # safe state: zero torque plus damping of the last accepted speed (gravity compensation at the
            # last accepted posture, once there is one, unless the stop was an e-stop)
            self.envelope.safe_torque(self.dq_ok_rad_s, exo.gravity_nm, self.tau_cmd,
                                      self.have_ok and not self.estop.active)
        elif not fresh or self.slave_faulted:
            # slave silent, not yet heard, or faulted: gravity compensation without force feedback
            self.envelope.safe_torque(state.dq_rad_s, exo.gravity_nm, self.tau_cmd, True)
        else:
            # the limits shape what the controller adds beyond the device's gravity compensation, never G
            self.envelope_status = self.envelope.apply(state.q_rad, state.dq_rad_s, self.tau_raw, self.tau_cmd,
                                                       exo.gravity_nm)
        if self.jam is not None and not self.safe and sensor_ok:
            code = self.jam.update(t, state.q_rad, state.dq_rad_s, fout.q_d_rad, self.tau_cmd,
                                   state.tau_measured_nm if self.senses_torque else None, self._tau_prev)
            if code:
                j = self.jam.joint
                self._fault(t, "jam", F.JAM_STALL if code == 1 else F.JAM_TORQUE_MISMATCH,
                            f"exoskeleton joint {self.exo.joint_names[j]} jammed (code {code}): torque "
                            f"{self.tau_cmd[j]:.2f} N m, speed {state.dq_rad_s[j]:.3f} rad/s")
                self.envelope.safe_torque(self.dq_ok_rad_s, exo.gravity_nm, self.tau_cmd, False)
        self._tau_prev[:] = self.tau_cmd
        t4 = ns()
        st[3] += t4 - t3
        try:
            self.device.write(self.tau_cmd)
        except Exception as err:
            self._fault(t, f"master:{self.device.plugin_name}", F.PLUGIN_EXCEPTION,
                        f"write(): {type(err).__name__}: {err}")
            self.device.safe_stop()
        st[4] += ns() - t4

    def haptic_round_trip_ms(self) -> dict:
        """The round trips so far, from a sample's send time to the tick whose torque used the first report
        answering it: ``{"p50", "p99", "max", "count", "resolution_ms", "over_range"}``, ms
        (:func:`~exoframe.runtime.end_to_end.round_trip_percentiles`)."""
        return round_trip_percentiles(self.round_trip_hist, ROUND_TRIP_BIN_S, self.round_trip_over)

    def shutdown(self) -> None:
        """Safe stop and release the device; never raises. A device's diagnostics (``diagnostics()``, e.g. the
        CAN buses' counts) close the events (so the MCAP's ``/events`` has them too)."""
        diag = getattr(self.device, "diagnostics", None)
        if callable(diag):
            try:
                import json

                self.events.append((self.t, "device_diagnostics", json.dumps(diag(), separators=(",", ":"))))
            except Exception:
                pass
        for fn in (self.device.safe_stop, self.device.close):
            try:
                fn()
            except Exception:
                pass
