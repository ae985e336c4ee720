"""A runaway strategy (tau_ff = the motors' full torque from t = 1 s) on the dynamic simulated exo, across the
operator's hand mass (0-1 kg; de Leva's adult range is about 0.3-0.6 kg): the measured speed is watched, the
station faults ``master_overspeed`` and no joint stays above 1.25x its limit for more than 10 ms."""

import numpy as np
import pytest

pytest.importorskip("pybullet")

from exoframe.experiments.faults_operator import RUNAWAY_T_S, install_runaway, watch_speed  # noqa: E402
from exoframe.profile import load_profile  # noqa: E402
from exoframe.runtime import RunOptions, build_session  # noqa: E402
from exoframe.safety import faults as F  # noqa: E402
from exoframe.safety.overspeed import OverspeedWatch  # noqa: E402

TICK_S = 0.002


def _run(hand_kg):
    prof = load_profile("profiles/demo.toml")
    s = build_session(prof, RunOptions(duration_s=1.2, rate_hz=500, record=False, master="sim-exo",
                                       master_config={"mode": "dynamic", "hand_mass_kg": hand_kg}))
    install_runaway(s)
    speed = watch_speed(s)
    s.run(after_tick=speed["after_tick"])
    return s, speed


@pytest.mark.parametrize("hand_kg", [0.0, 0.3, 0.445, 0.7, 1.0])
def test_runaway_faults_master_overspeed_and_never_stays_over_the_margin(hand_kg):
    s, speed = _run(hand_kg)
    over_ms = speed["over_margin_ticks"] * TICK_S * 1e3
    assert over_ms <= 10.0 + 1e-9, (hand_kg, speed)
    codes = [f.code for f in s.faults_master.faults]
    # with no hand the wrist's first step can exceed the sensor check's impossible speed first: also a fault
    assert F.MASTER_OVERSPEED in codes or (hand_kg == 0.0 and F.SENSOR_VELOCITY in codes), codes
    first = s.faults_master.faults[0]
    assert RUNAWAY_T_S <= first.t_s <= RUNAWAY_T_S + 0.02, first
    # from the fault on the master is in its safe state: the strategy's torque is gone, damping only
    assert s.master.safe
    assert np.all(np.abs(s.master.tau_cmd) <= s.master.envelope.tau_max_nm + 1e-12)


def test_watch_counts_leak_and_trip_by_its_rules():
    lim = np.full(7, 2.0)
    w = OverspeedWatch(lim, TICK_S)
    over = np.zeros(7)
    over[5] = 2.6  # 1.3x: past the margin
    calm = np.zeros(7)
    assert w.check(over) == 0  # one reading is a glitch
    assert w.check(calm) == 0 and w.check(calm) == 0 and w.check(calm) == 0
    assert w.check(over) == 0  # the glitch leaked away
    assert w.check(calm) == 0
    assert w.check(over) == 6 and w.joint == 5  # above, below, above: two of three
    w.reset()
    just = np.zeros(7)
    just[2] = 2.1  # over the limit, under the margin
    hits = [w.check(just) for _ in range(5)]
    assert hits == [0, 0, 0, 0, 3]  # 10 ms at 500 Hz
    w.reset()
    alt = [w.check(just if k % 2 == 0 else calm) for k in range(20)]
    assert not any(alt)  # half the time over: the net count never grows
