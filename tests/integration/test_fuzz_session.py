"""Property test (issue 16): random non-finite and out-of-range values in every plugin output and link record.

The full in-process session (``profiles/demo.toml``: simulated exoskeleton, pybullet Panda, scaled pose mapping,
no feedback; simulated clock) runs many short seeded sessions. At random ticks a random subset of one array of a
plugin's output (written AFTER the plugin wrote it, as ``exoframe.experiments.faults`` wraps plugins) or of a link
record's array fields (after the in-process link delivered it, i.e. between send and poll) is overwritten with
nan, +inf, -inf or +-1e6. On every tick, every torque the master writes to its device must be finite and inside
the envelope, and every command the slave robot receives must be finite and inside its joint limits.
"""

import numpy as np
import pytest

pytest.importorskip("pybullet")

from exoframe.profile import load_profile  # noqa: E402
from exoframe.runtime import RunOptions, build_session  # noqa: E402

PROFILE = "profiles/demo.toml"
RATE_HZ = 500.0
SESSIONS = 20
TICKS = 5000  # per session: 20 x 5000 = 10^5 ticks
#: chance per tick and per injection site that the site's output is corrupted on that tick
P_INJECT = 0.0015
BAD = np.array([np.nan, np.inf, -np.inf, 1e6, -1e6])
TOL = 1e-9
#: ticks a fault stays latched before the fuzzer resets it as an operator would (0.1 s)
RESET_AFTER_TICKS = 50

#: the arrays corrupted at each site (those the record has; a missing one is skipped)
MASTER_READ = ("q_rad", "dq_rad_s", "tau_measured_nm", "arm_lengths_m")
MAPPING_OUT = ("q_rad", "dq_rad_s", "target_pos_m", "target_quat_xyzw")
FEEDBACK_OUT = ("q_d_rad", "dq_d_rad_s", "tau_ff_nm")
SLAVE_READ = ("q_rad", "dq_rad_s", "ee_pos_m", "ee_quat_xyzw", "wrench_n")
SAMPLE_FIELDS = ("q_rad", "dq_rad_s", "ee_pos_m", "ee_quat_xyzw", "arm_lengths_m")
REPORT_FIELDS = ("q_rad", "ee_pos_m", "ee_quat_xyzw", "target_pos_m", "wrench_n")


class Fuzzer:
    """Seeded corruption of one session's plugin outputs and link records; collects every envelope violation."""

    def __init__(self, sess, rng: np.random.Generator) -> None:
        self.s, self.rng = sess, rng
        self.violations: list[str] = []
        self.injections = 0
        self.writes = 0
        self.commands = 0
        self.t = 0.0
        self.resets = 0
        self._latched: dict[int, int] = {}
        m, sl = sess.master, sess.slave
        self.tau_max = np.array(m.envelope.tau_max_nm, dtype=float)
        robot = sl.slave
        self.q_min = np.array(robot.q_min_rad, dtype=float)
        self.q_max = np.array(robot.q_max_rad, dtype=float)
        self.dq_max = np.array(robot.dq_max_rad_s, dtype=float)
        self._wrap(m.device, "read", lambda orig: lambda ts, state: (orig(ts, state), self._hit(state, MASTER_READ)))
        self._wrap(sl.mapping, "map",
                   lambda orig: lambda smp, st, out: (orig(smp, st, out), self._hit(out, MAPPING_OUT)))
        self._wrap(m.feedback, "compute", lambda orig: lambda inp, out: (orig(inp, out), self._hit(out, FEEDBACK_OUT)))
        self._wrap(robot, "read", lambda orig: lambda state: (orig(state), self._hit(state, SLAVE_READ)))
        # a link record: corrupted after the in-process link delivered it, before the station reads it
        self._wrap(sess.link.slave, "poll_sample",
                   lambda orig: lambda out, ts: self._poll(orig, out, ts, SAMPLE_FIELDS))
        self._wrap(sess.link.master, "poll_report",
                   lambda orig: lambda out, ts: self._poll(orig, out, ts, REPORT_FIELDS))
        self._wrap(m.device, "write", self._check_write)
        self._wrap(robot, "command", self._check_command)

    @staticmethod
    def _wrap(obj, name, make):
        setattr(obj, name, make(getattr(obj, name)))

    def _hit(self, rec, fields) -> None:
        """With probability P_INJECT, overwrite a random subset of one of ``rec``'s arrays with bad values."""
        if self.rng.random() >= P_INJECT:
            return
        arr = getattr(rec, self.rng.choice(fields), None)
        if arr is None or np.size(arr) == 0:
            return
        k = arr.size
        idx = self.rng.choice(k, size=int(self.rng.integers(1, k + 1)), replace=False)
        arr[idx] = self.rng.choice(BAD, size=idx.size)
        self.injections += 1

    def _poll(self, orig, out, ts, fields) -> bool:
        got = orig(out, ts)
        if got:
            self._hit(out, fields)
        return got

    def _check_write(self, orig):
        def write(tau):
            self.writes += 1
            tau_ = np.asarray(tau, dtype=float)
            if not np.all(np.isfinite(tau_)):
                self.violations.append(f"t={self.t:.3f}: master wrote non-finite torque {tau_}")
            elif np.any(np.abs(tau_) > self.tau_max + TOL):
                self.violations.append(f"t={self.t:.3f}: master torque {tau_} outside the envelope {self.tau_max}")
            orig(tau)
        return write

    def _check_command(self, orig):
        def command(q, dq):
            self.commands += 1
            q_, dq_ = np.asarray(q, dtype=float), np.asarray(dq, dtype=float)
            if not (np.all(np.isfinite(q_)) and np.all(np.isfinite(dq_))):
                self.violations.append(f"t={self.t:.3f}: slave commanded non-finite q={q_} dq={dq_}")
            elif np.any(q_ < self.q_min - TOL) or np.any(q_ > self.q_max + TOL):
                self.violations.append(f"t={self.t:.3f}: slave q command {q_} outside [{self.q_min}, {self.q_max}]")
            elif np.any(np.abs(dq_) > self.dq_max + TOL):
                self.violations.append(f"t={self.t:.3f}: slave dq command {dq_} above {self.dq_max}")
            orig(q, dq)
        return command

    def before_tick(self, s, i, t) -> None:
        """Keep the tick time; an operator reset of a fault latched for RESET_AFTER_TICKS, so the stations resume
        and later corruption meets them in motion (and the resume path itself is fuzzed) rather than in hold."""
        self.t = t
        for log in (s.faults_master, s.faults_slave):
            if not log.active:
                self._latched[id(log)] = 0
                continue
            n = self._latched.get(id(log), 0) + 1
            self._latched[id(log)] = n
            if n >= RESET_AFTER_TICKS:
                log.reset("fuzz: operator reset", t)
                self._latched[id(log)] = 0
                self.resets += 1


@pytest.fixture(scope="module")
def profile():
    return load_profile(PROFILE)


def test_no_corrupted_value_ever_leaves_the_envelope(profile):
    rng = np.random.default_rng(20261217)
    total_ticks = injections = writes = commands = 0
    violations = []
    for k in range(SESSIONS):
        sess = build_session(profile, RunOptions(duration_s=TICKS / RATE_HZ, rate_hz=RATE_HZ, record=False))
        fz = Fuzzer(sess, np.random.default_rng(rng.integers(1 << 63)))
        sess.run(before_tick=fz.before_tick)
        total_ticks += sess.ticks_done
        injections += fz.injections
        writes += fz.writes
        commands += fz.commands
        violations += [f"session {k}: {v}" for v in fz.violations[:5]]
    assert not violations, "\n".join(violations[:20])
    assert total_ticks >= 100_000
    # the property was exercised: corruption happened, the master wrote every tick, the slave was commanded
    assert injections >= 100 and writes >= total_ticks and commands > total_ticks // 4


def test_the_checks_see_a_torque_or_command_outside_the_envelope(profile):
    # the property's own checks are live: a bad torque or slave command reaching the plugins is a violation
    sess = build_session(profile, RunOptions(duration_s=0.01, rate_hz=RATE_HZ, record=False))
    fz = Fuzzer(sess, np.random.default_rng(0))
    n = len(fz.tau_max)
    sess.master.device.write(np.full(n, np.nan))
    sess.master.device.write(fz.tau_max + 1e-3)
    sess.slave.slave.command(fz.q_max + 1e-3, np.zeros(len(fz.q_max)))
    sess.slave.slave.command(np.clip(np.zeros(len(fz.q_max)), fz.q_min, fz.q_max), np.full(len(fz.q_max), np.inf))
    assert len(fz.violations) == 4, fz.violations
