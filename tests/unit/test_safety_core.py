"""Fault log, watchdog, e-stop, sensor check: the small pieces of the safety layer."""

import math
import os
import signal

import numpy as np
import pytest

from exoframe.safety import faults as F
from exoframe.safety.estop import Estop
from exoframe.safety.faults import Fault, FaultLog
from exoframe.safety.sensor_check import (
    ARM_LENGTH_JUMP,
    IMPOSSIBLE_VELOCITY,
    NONFINITE,
    OK,
    OUT_OF_RANGE,
    MasterSensorCheck,
)
from exoframe.safety.watchdog import Watchdog

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")


def test_fault_log_latches_records_and_never_clears_silently():
    seen = []
    log = FaultLog("master", on_fault=seen.append)
    assert not log.active
    f = log.raise_fault(0.5, "sensor_check", F.SENSOR_NONFINITE, "joint 2 NaN")
    assert isinstance(f, Fault) and f.station == "master" and f.t_s == 0.5
    assert log.active and seen == [f]
    # the same persisting condition is counted, not appended
    assert log.raise_fault(0.6, "sensor_check", F.SENSOR_NONFINITE, "again") is f
    assert len(log.faults) == 1 and log.repeats[("sensor_check", F.SENSOR_NONFINITE)] == 1
    with pytest.raises(ValueError, match="reason"):
        log.reset("")
    r = log.reset("operator checked the sensor", t_s=1.0)
    assert not log.active and r.code == F.RESET and "sensor_nonfinite" in r.message
    # the fault is still there after the reset, and the reset itself is recorded
    assert [e.code for e in log.entries] == [F.SENSOR_NONFINITE, F.RESET]
    assert log.faults == (f,)
    assert log.to_list()[0] == {"t_s": 0.5, "station": "master", "source": "sensor_check",
                                "code": F.SENSOR_NONFINITE, "message": "joint 2 NaN"}
    # after reset the same fault is a new record
    g = log.raise_fault(2.0, "sensor_check", F.SENSOR_NONFINITE)
    assert g is not f and len(log.faults) == 2


def test_fault_log_survives_a_broken_observer():
    def boom(_):
        raise RuntimeError("observer bug")

    log = FaultLog("slave", on_fault=boom)
    log.raise_fault(0.0, "x", F.ESTOP)
    assert log.active and log.callback_errors == 1


def test_watchdog_expires_only_after_timeout():
    w = Watchdog(0.005)
    assert not w.expired(100.0)  # never fed nor armed
    w.feed(1.0)
    assert not w.expired(1.005)
    assert w.expired(1.0051)
    w.feed(1.0051)
    assert not w.expired(1.006)
    with pytest.raises(ValueError, match="timeout"):
        Watchdog(0.0)


def test_estop_latches_until_explicit_reset_and_keeps_first_source():
    calls = []
    e = Estop(on_trigger=lambda s, t: calls.append((s, t)))
    assert e.trigger("key", 1.0)
    assert not e.trigger("link", 2.0)
    assert e.active and e.source == "key" and e.t_s == 1.0 and e.count == 2 and calls == [("key", 1.0)]
    e.reset("operator released", 3.0)
    assert not e.active and e.history[-1] == ("reset", 3.0, "operator released")


def test_estop_from_sigterm_and_sigint():
    e = Estop()
    before = signal.getsignal(signal.SIGINT)  # default_int_handler, or SIG_IGN when started as a background job
    e.install_signal_handlers(clock=lambda: 42.0)
    try:
        os.kill(os.getpid(), signal.SIGTERM)
        assert e.active and e.source == "sigterm" and e.t_s == 42.0
        e.reset()
        os.kill(os.getpid(), signal.SIGINT)
        assert e.active and e.source == "sigint"
    finally:
        e.restore_signal_handlers()
    assert signal.getsignal(signal.SIGINT) is before


def _check():
    lo = np.radians([-60, -30, -90, 0, -90, -70, -30])
    hi = np.radians([180, 180, 90, 150, 90, 80, 30])
    return MasterSensorCheck(lo, hi, dt_s=0.001, margin_rad=math.radians(10)), lo, hi


def test_sensor_check_codes():
    c, lo, hi = _check()
    q = (lo + hi) / 2
    dq = np.zeros(7)
    arm = np.array([0.33, 0.25])
    assert c.check(q, dq, arm) == OK
    bad = q.copy()
    bad[3] = np.nan
    assert c.check(bad, dq, arm) == NONFINITE and c.last_joint == 3
    bad = dq.copy()
    bad[1] = np.inf
    assert c.check(q, bad, arm) == NONFINITE and c.last_joint == 1
    bad = q.copy()
    bad[0] = hi[0] + math.radians(11)
    assert c.check(bad, dq, arm) == OUT_OF_RANGE and c.last_joint == 0
    ok = q.copy()
    ok[0] = q[0] + math.radians(0.5)  # 0.5 deg in 1 ms = 500 deg/s: credible
    assert c.check(ok, dq, arm) == OK
    bad = ok.copy()
    bad[2] += math.radians(2.0)  # 2 deg in one 1 ms tick = 2000 deg/s
    assert c.check(bad, dq, arm) == IMPOSSIBLE_VELOCITY and c.last_joint == 2
    bad = dq.copy()
    bad[4] = math.radians(1200)
    assert c.check(ok, bad, arm) == IMPOSSIBLE_VELOCITY
    jump = np.array([0.33, 0.25 + 0.006])
    assert c.check(ok, dq, jump) == ARM_LENGTH_JUMP and "forearm" in c.describe(ARM_LENGTH_JUMP)
    assert c.check(ok, dq, np.array([np.nan, np.nan])) == OK  # not sensed
    assert c.check(ok, dq, np.array([0.50, 0.25])) == OUT_OF_RANGE
    assert F.SENSOR_CODES[ARM_LENGTH_JUMP] == F.SENSOR_ARM_JUMP
