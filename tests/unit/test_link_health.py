"""LinkHealth filtering and counters, and the clock-offset estimator against a known synthetic offset."""

import numpy as np
import pytest

from exoframe.link.health import (
    ACCEPT,
    DUPLICATE,
    FOREIGN,
    HANDSHAKE,
    HANDSHAKE_RECORDS,
    OLD_SESSION,
    REORDERED,
    STALE,
    ClockOffset,
    LinkHealth,
    make_incarnation,
)

SID = 0xC0FFEE
INC = 1000


def seq(n, inc=INC):
    return (inc << 32) | n


def test_in_order_stream_is_accepted_and_gaps_count_as_lost():
    h = LinkHealth(SID, own_incarnation=7, stale_after_s=0.1)
    for n in (1, 2, 3, 6, 7):  # 4 and 5 never arrive
        assert h.classify(SID, seq(n), 0.0, 0.0) == ACCEPT
    s = h.summary()
    assert (s["received"], s["accepted"], s["lost"], s["reordered"], s["duplicates"]) == (5, 5, 2, 0, 0)


def test_duplicate_and_late_records_are_told_apart():
    h = LinkHealth(SID, 7, 0.1)
    for n in (1, 2, 4):
        h.classify(SID, seq(n), 0.0, 0.0)
    assert h.lost == 1
    assert h.classify(SID, seq(4), 0.0, 0.0) == DUPLICATE  # the newest again
    assert h.classify(SID, seq(2), 0.0, 0.0) == DUPLICATE  # an older one again
    assert h.classify(SID, seq(3), 0.0, 0.0) == REORDERED  # the missing one, late: no longer lost
    assert h.lost == 0
    assert h.classify(SID, seq(3), 0.0, 0.0) == DUPLICATE  # ...and its duplicate
    assert (h.duplicates, h.reordered, h.accepted) == (3, 1, 3)


def test_other_session_and_older_incarnation_are_refused():
    h = LinkHealth(SID, 7, 0.1)
    assert h.classify(SID + 1, seq(1), 0.0, 0.0) == FOREIGN
    assert h.classify(SID, seq(5), 0.0, 0.0) == ACCEPT
    # another run of the sender without a handshake is held, never used (issue 16 item 5)
    assert h.classify(SID, seq(99, inc=INC - 1), 0.0, 0.0) == HANDSHAKE
    # a restarted sender: new incarnation, counter back at 1, accepted once its handshake (records echoing
    # our stream) completes, and counted as a restart
    h.last_sent_seq = (7 << 32) | 3
    for n in range(1, HANDSHAKE_RECORDS + 1):
        v = h.classify(SID, seq(n, inc=INC + 1), 0.0, 0.0, h.last_sent_seq, 0.0)
    assert v == ACCEPT
    assert h.peer_restarts == 1 and h.lost == 0
    assert h.classify(SID, seq(6), 0.0, 0.0) == OLD_SESSION  # the previous run is now old
    assert (h.foreign, h.old_session) == (1, 1)


def test_stale_records_are_refused_once_the_offset_is_known():
    h = LinkHealth(SID, own_incarnation=7, stale_after_s=0.05)
    # remote clock = local + 10 s; close one round trip of 2 ms so the offset is known
    h.classify(SID, seq(1), 10.000, 0.001)
    h.on_echo((7 << 32) | 1, echo_t_s=-0.001, t_send_remote_s=10.000, t_local_s=0.001)
    assert h.offset.valid and h.offset.theta_s == pytest.approx(10.0, abs=1e-9)
    assert h.classify(SID, seq(2), 10.010, 0.012) == ACCEPT  # 2 ms old
    assert h.classify(SID, seq(3), 10.020, 0.090) == STALE  # 70 ms old > 50 ms
    s = h.summary()
    assert s["stale"] == 1 and s["latency_one_way_us"]["max"] == pytest.approx(70e3, rel=1e-6)


def test_echo_of_an_older_own_incarnation_is_not_a_round_trip():
    h = LinkHealth(SID, own_incarnation=7, stale_after_s=0.1)
    h.on_echo((6 << 32) | 5, 0.0, 0.0, 0.001)
    assert not h.offset.valid and h.summary()["round_trip_us"]["n"] == 0


def test_echo_for_send_adds_the_hold_time():
    h = LinkHealth(SID, 7, 0.1)
    assert h.echo_for_send(1.0) == (0, 0.0)  # nothing received yet
    h.classify(SID, seq(3), t_send_s=50.0, t_local_s=2.0)
    echo_seq, echo_t = h.echo_for_send(2.004)  # held 4 ms before echoing
    assert echo_seq == seq(3) and echo_t == pytest.approx(50.004)


def test_clock_offset_recovers_a_known_offset_under_queueing_noise():
    # ground truth: remote clock = local + theta; each path 100 us + exponential queueing
    rng = np.random.default_rng(3)
    theta = 1234.5678
    est = ClockOffset(window=256)
    for _ in range(2000):
        t1 = rng.uniform(0, 100)  # local send of the echoed record
        up = 100e-6 + rng.exponential(300e-6)
        hold = rng.uniform(0, 1e-3)
        down = 100e-6 + rng.exponential(300e-6)
        t3_remote = t1 + up + hold + theta
        t4 = t1 + up + hold + down
        echo_t = t1 + hold  # what the remote puts on the wire: echoed time advanced by its hold
        est.add(t4 - echo_t, t3_remote, t4)
    # the min-RTT sample has almost no queueing: error bounded by half the path asymmetry, ~tens of us
    assert est.theta_s == pytest.approx(theta, abs=50e-6)
    assert 200e-6 <= est.best_rtt_s < 260e-6


def test_incarnation_fits_32_bits_and_is_never_zero():
    # (wall-clock incarnations were replaced by random ones: tests/unit/test_link_incarnation.py)
    assert all(0 < make_incarnation() < 2**32 for _ in range(100))


def test_bad_stale_bound_is_rejected():
    with pytest.raises(ValueError, match="stale_after_s"):
        LinkHealth(SID, 7, 0.0)
