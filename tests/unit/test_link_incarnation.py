"""Issue 16 item 5: a new peer incarnation is adopted only through a handshake; a locked-out peer is visible;
incarnations do not come from the wall clock."""

import time

import pytest

from exoframe.link.health import (
    ACCEPT,
    HANDSHAKE,
    HANDSHAKE_RECORDS,
    OLD_SESSION,
    STALE,
    LinkHealth,
    make_incarnation,
)

SID = 0xC0FFEE
OWN = 7
PEER = 1000
FORGED = 0xFFFFFFFF


def seq(n, inc=PEER):
    return (inc << 32) | n


def fresh_link():
    """A slave-side health that has accepted PEER's records 1..5 and sent its own records up to 100."""
    h = LinkHealth(SID, OWN, stale_after_s=0.05)
    h.last_sent_seq = seq(100, OWN)
    for n in range(1, 6):
        assert h.classify(SID, seq(n), 0.001 * n, 0.001 * n) == ACCEPT
    return h


def candidate(h, inc, n, t, rtt=0.001, echo=None, t_send=None):
    """One record of incarnation ``inc`` echoing our newest sent record, closing a round trip of ``rtt``."""
    echo = h.last_sent_seq if echo is None else echo
    return h.classify(SID, seq(n, inc), t if t_send is None else t_send, t, echo, t - rtt)


def test_one_forged_higher_incarnation_neither_takes_over_nor_locks_out_the_real_peer():
    h = fresh_link()
    assert h.classify(SID, seq(1, FORGED), 0.006, 0.006) == HANDSHAKE  # no echo of our stream: held
    for n in range(6, 400):  # the real peer goes on: still accepted, never dropped as old_session
        assert h.classify(SID, seq(n), 0.001 * n, 0.001 * n) == ACCEPT
    assert h.peer_incarnation == PEER and h.old_session == 0 and h.peer_restarts == 0
    assert not h.locked_out and h.summary()["handshake"] == 1


def test_a_new_incarnation_is_adopted_after_k_consecutive_in_order_echoing_records():
    h = fresh_link()
    new = 0x1234
    t = 1.0
    for n in range(1, HANDSHAKE_RECORDS):
        assert candidate(h, new, n, t) == HANDSHAKE
        t += 0.002
    assert h.classify(SID, seq(6), 0.006, 0.006) == ACCEPT  # the current peer is still served meanwhile
    assert candidate(h, new, HANDSHAKE_RECORDS, t) == ACCEPT
    assert h.peer_incarnation == new and h.peer_restarts == 1
    assert h.classify(SID, seq(7), 0.007, t) == OLD_SESSION  # the replaced run is retired


@pytest.mark.parametrize("bad", ["no_echo", "other_incarnation_echo", "echo_ahead_of_sent", "stale_rtt",
                                 "out_of_order"])
def test_an_implausible_record_restarts_the_handshake(bad):
    h = fresh_link()
    new = 0x4321
    t = 1.0
    for n in range(1, HANDSHAKE_RECORDS):  # one short of adoption
        assert candidate(h, new, n, t) == HANDSHAKE
        t += 0.002
    n = HANDSHAKE_RECORDS
    if bad == "no_echo":
        v = candidate(h, new, n, t, echo=0)
    elif bad == "other_incarnation_echo":
        v = candidate(h, new, n, t, echo=seq(99, OWN + 1))
    elif bad == "echo_ahead_of_sent":
        v = candidate(h, new, n, t, echo=h.last_sent_seq + 1)
    elif bad == "stale_rtt":
        v = candidate(h, new, n, t, rtt=1.0)
    else:
        v = candidate(h, new, 2, t)
    assert v == HANDSHAKE and h.peer_incarnation == PEER
    # the count starts again: K more good records are needed
    for k in range(1, HANDSHAKE_RECORDS):
        t += 0.002
        assert candidate(h, new, n + k, t) == HANDSHAKE
    t += 0.002
    assert candidate(h, new, n + HANDSHAKE_RECORDS, t) == ACCEPT


def test_staleness_stays_checked_across_an_adoption():
    h = fresh_link()
    new = 0x5555
    t = 10.0
    # the new run's clock is 3 s behind ours; its records take ~0.5 ms one way
    for n in range(1, HANDSHAKE_RECORDS + 1):
        v = candidate(h, new, n, t, rtt=0.001, t_send=t - 3.0 - 0.0005)
        t += 0.002
    assert v == ACCEPT
    unchecked = h.unchecked_age
    assert h.offset.valid and h.offset.theta_s == pytest.approx(-3.0, abs=1e-3)
    # a record 0.2 s old by the new run's clock is stale at once (on main: accepted unchecked)
    assert h.classify(SID, seq(HANDSHAKE_RECORDS + 1, new), t - 3.0 - 0.2, t) == STALE
    assert h.classify(SID, seq(HANDSHAKE_RECORDS + 2, new), t - 3.0, t) == ACCEPT
    assert h.unchecked_age == unchecked


def test_our_echo_answers_the_candidate_during_the_handshake():
    h = fresh_link()
    assert h.echo_for_send(0.0061)[0] == seq(5)
    candidate(h, 0x77, 1, 0.0062)
    assert h.echo_for_send(0.0063)[0] == seq(1, 0x77)  # the handshake is answered
    assert h.echo_for_send(0.0062 + 0.06)[0] == seq(5)  # a candidate gone quiet is no longer answered


def test_a_retired_peer_that_keeps_sending_is_locked_out():
    h = fresh_link()
    new = 0x9999
    t = 1.0
    for n in range(1, HANDSHAKE_RECORDS + 1):
        candidate(h, new, n, t)
        t += 0.002
    assert h.peer_incarnation == new and not h.locked_out
    for k in range(40):  # the replaced peer keeps sending at 500 Hz for 80 ms: not yet > 50 ms... then yes
        assert h.classify(SID, seq(10 + k), t, t) == OLD_SESSION
        t += 0.002
    assert h.locked_out and h.lockouts == 1
    s = h.summary()
    assert s["peer_locked_out"] is True and s["lockouts"] == 1


def test_a_few_late_records_of_a_retired_peer_are_not_a_lock_out():
    h = fresh_link()
    t = 1.0
    for n in range(1, HANDSHAKE_RECORDS + 1):
        candidate(h, 0xAB, n, t)
        t += 0.002
    for k in range(5):  # in flight when it died
        h.classify(SID, seq(10 + k), t, t)
        t += 0.002
    assert h.old_session == 5 and not h.locked_out


def test_incarnations_do_not_depend_on_the_wall_clock(monkeypatch):
    monkeypatch.setattr(time, "time", lambda: 1.75e9)
    monkeypatch.setattr(time, "time_ns", lambda: 1_750_000_000 * 10**9)
    incs = {make_incarnation() for _ in range(64)}
    assert len(incs) == 64, "two runs at the same wall time got the same incarnation"
    assert all(0 < i < 2**32 for i in incs)


def test_bad_lockout_time_is_rejected():
    with pytest.raises(ValueError, match="lockout_after_s"):
        LinkHealth(SID, OWN, 0.1, lockout_after_s=float("inf"))
