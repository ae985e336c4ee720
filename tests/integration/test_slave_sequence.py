"""The slave station's sequence check is per sender incarnation (the upper 32 bits of a sequence number).

Incarnations are random per run, so a restarted master may carry a lower one: its first samples must not be
taken for out-of-order ones (they were, when incarnations were random and the check compared whole numbers:
the slave then faulted and held for the rest of the run). Within one incarnation a repeated or older
sequence number is still a recorded fault.
"""

from __future__ import annotations

from pathlib import Path

from exoframe.profile import load_profile
from exoframe.runtime import RunOptions, build_session
from exoframe.safety import faults as F

PROFILE = Path(__file__).resolve().parents[2] / "profiles" / "demo.toml"


def _run(schedule: dict) -> list:
    """A 0.4 s in-process session whose master counter is set to ``schedule[tick]`` before that tick."""
    s = build_session(load_profile(str(PROFILE)), RunOptions(duration_s=0.4, record=False))

    def before(sess, i, t):
        if i in schedule:
            sess.master._seq = schedule[i]

    s.run(before_tick=before)
    return [f["code"] for f in s.faults_slave.to_list()]


def test_a_lower_incarnation_after_a_restart_is_not_out_of_order():
    hi, lo = 0xF000_0000 << 32, 0x1000_0000 << 32
    codes = _run({50: hi, 100: lo})  # the sender restarts with a lower incarnation at tick 100
    assert F.LINK_OUT_OF_ORDER not in codes, codes


def test_an_older_sequence_number_of_the_same_incarnation_is_still_a_fault():
    inc = 0x1234_5678 << 32
    codes = _run({50: inc + 1000, 100: inc + 10})  # the same run's counter goes back
    assert F.LINK_OUT_OF_ORDER in codes, codes
