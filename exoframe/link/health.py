"""Link health: what each station learns about the stream it receives, and the clock offset to the other host.

Every received record passes :meth:`LinkHealth.classify`, which decides whether the station may use it and
counts why not. Sequence numbers carry the sender's *incarnation* in their upper 32 bits: a random nonzero
32-bit number per run (:func:`make_incarnation`; nothing depends on the wall clock going forward), so a
record from another run of the other station is recognisable as such.

Incarnation handshake. The first incarnation heard is adopted at once (the session's first contact, which
mTLS and the stations' ``wait_for_peer`` already gate). After that a *different* incarnation (a restarted
peer, or a forger) is only a candidate: its records are held (``HANDSHAKE``, never used) and answered (our
outgoing echo names the candidate's newest record, so a real restarted peer sees its own records come back)
until :data:`HANDSHAKE_RECORDS` consecutive candidate records are each

* in order (sequence strictly increasing within the candidate incarnation),
* a plausible echo of *our* stream: ``echo_seq`` is of our own incarnation and not ahead of what we sent,
* fresh: the round trip closed by that echo is ``0 <= rtt <= 2 * stale_after_s``.

Any record failing one of these restarts the count. While the handshake runs the current peer's records are
still accepted, so one forged sample can no longer lock the real peer out. On adoption the clock offset is
seeded from the candidate's own handshake round trips, so staleness stays checked from the first record used
(no ``unchecked_age`` window), and the replaced incarnation is *retired*: its records are dropped as
``OLD_SESSION`` for good. A retired peer that keeps sending (``OLD_SESSION`` drops spanning more than
``lockout_after_s`` without a gap of that length) is *locked out*: :attr:`LinkHealth.locked_out` latches and
``lockouts`` counts it, for the station to record as a link fault.

Clock offset (eq.-free, NTP-style): every record echoes the newest record its sender had received
(``echo_seq``) with ``echo_t_s`` set on the wire to that record's send time *plus the time it was held*
before the echo went out. So for an echo arriving here at local time ``t4``::

    rtt   = t4 - echo_t_s                  (pure transport, both directions)
    theta = t_send_remote - (t4 - rtt/2)   (remote clock minus local clock, if the two paths are symmetric)

The estimate is theta of the smallest round trip in a sliding window (queueing only ever adds delay), and the
one-way latency of a record is ``t_recv - (t_send_remote - theta)``. All per-record work is O(1) on
preallocated numpy arrays except one ``argmin`` over the window when a new echo arrives.
"""

from __future__ import annotations

import secrets

import numpy as np

# classify() results
ACCEPT = 0
MALFORMED = 1  # wrong size / magic / version / kind (counted by the caller, which parses)
FOREIGN = 2  # session id of another session
OLD_SESSION = 3  # an older incarnation of the sender
DUPLICATE = 4
REORDERED = 5  # older than the newest already received (arrived out of order)
STALE = 6  # older than the staleness bound by the offset-corrected clock
HANDSHAKE = 7  # a record of a new peer incarnation, held (not used) until its handshake completes

#: consecutive in-order, fresh, echo-plausible records a new peer incarnation needs before it is adopted
HANDSHAKE_RECORDS = 8
#: how many replaced peer incarnations are remembered (their records are OLD_SESSION, never candidates)
_RETIRED = 8
_SEQ_MASK = (1 << 32) - 1


def make_incarnation() -> int:
    """A random nonzero 32-bit incarnation for this run of a station (independent of the wall clock)."""
    while True:
        inc = secrets.randbits(32)
        if inc:
            return inc


def _pct(x: np.ndarray) -> dict:
    if x.size == 0:
        return {"p50": None, "p99": None, "max": None, "n": 0}
    p50, p99 = np.percentile(x, [50.0, 99.0])
    return {"p50": float(p50), "p99": float(p99), "max": float(x.max()), "n": int(x.size)}


class ClockOffset:
    """Remote-minus-local clock offset from round trips: theta of the minimum-RTT sample in a sliding window."""

    def __init__(self, window: int = 512) -> None:
        self._rtt = np.full(window, np.inf)
        self._theta = np.zeros(window)
        self._i = 0
        self.n = 0
        self.theta_s = 0.0
        self.best_rtt_s = float("inf")
        self.valid = False

    def add(self, rtt_s: float, t_send_remote_s: float, t_recv_local_s: float) -> None:
        """One round trip of ``rtt_s`` whose closing record was sent at remote time ``t_send_remote_s``."""
        if not rtt_s >= 0.0:  # negative or NaN: an echo we cannot interpret (clock jump); ignore
            return
        i = self._i
        self._rtt[i] = rtt_s
        self._theta[i] = t_send_remote_s - (t_recv_local_s - 0.5 * rtt_s)
        self._i = (i + 1) % self._rtt.size
        self.n += 1
        k = int(np.argmin(self._rtt))
        self.best_rtt_s = float(self._rtt[k])
        self.theta_s = float(self._theta[k])
        self.valid = True

    def reset(self) -> None:
        """Forget everything (the other station restarted: its clock origin changed)."""
        self._rtt.fill(np.inf)
        self.n = 0
        self.valid = False
        self.best_rtt_s = float("inf")


class LinkHealth:
    """Counters, latency rings and the clock offset for one link end.

    ``session_id`` is the session this end belongs to; ``own_incarnation`` tags the sequence numbers this end
    sends (echoes of older incarnations of ourselves are not round trips); ``stale_after_s`` is the largest
    one-way age (offset-corrected) a record may have to be used. Latencies are in seconds internally and
    reported in microseconds.
    """

    def __init__(self, session_id: int, own_incarnation: int, stale_after_s: float, capacity: int = 1 << 16,
                 offset_window: int = 512, lockout_after_s: float | None = None) -> None:
        if not stale_after_s > 0.0:
            raise ValueError(f"stale_after_s must be > 0 s, got {stale_after_s}")
        if lockout_after_s is not None and not 0.0 < lockout_after_s < float("inf"):
            raise ValueError(f"lockout_after_s must be a finite time > 0 s, got {lockout_after_s}")
        self.session_id = int(session_id)
        self.own_incarnation = int(own_incarnation)
        self.stale_after_s = float(stale_after_s)
        self.offset = ClockOffset(offset_window)
        self._cap = int(capacity)
        self._one_way_s = np.zeros(self._cap)
        self._rtt_s = np.zeros(self._cap)
        self._n_one_way = 0
        self._n_rtt = 0
        self.sent = 0
        self.send_errors = 0
        self.received = 0  # records that arrived (before any filtering)
        self.accepted = 0
        self.malformed = 0
        self.foreign = 0
        self.old_session = 0
        self.duplicates = 0
        self.reordered = 0
        self.stale = 0
        self.lost = 0
        self.unchecked_age = 0  # accepted before a clock offset existed (age could not be checked)
        self.peer_restarts = 0
        self.peer_incarnation = -1
        self._last_seq = -1  # newest sequence number received from the current peer incarnation
        self._window = 0  # bit k set: seq (_last_seq - k) was received
        self._last_echo_seq = -1
        # the newest record received: its seq, its send time (remote clock) and when we got it (local)
        self.last_rx_seq = 0
        self.last_rx_t_send_s = 0.0
        self.last_rx_t_local_s = 0.0
        # incarnation handshake (see the module docstring)
        self.last_sent_seq = 0  # set by the sender: the newest seq we put on the wire
        self.handshake = 0  # records held while a new incarnation's handshake ran
        self._cand = -1  # candidate incarnation, or -1
        self._cand_n = 0  # consecutive good records from it
        self._cand_seq = -1
        self._cand_rtt = float("inf")  # its best handshake round trip, and that record's times
        self._cand_t_send = 0.0
        self._cand_t_local = 0.0
        self._cand_rx_seq = 0  # newest candidate record (what our echo answers while the handshake runs)
        self._cand_rx_t_send = 0.0
        self._cand_rx_t_local = 0.0
        self._retired = [-1] * _RETIRED
        self._n_retired = 0
        self._retire_i = 0
        # lock-out of a retired peer that keeps sending
        self.lockout_after_s = float(stale_after_s if lockout_after_s is None else lockout_after_s)
        self.locked_out = False
        self.lockouts = 0
        self._old_first_t = 0.0
        self._old_last_t = float("-inf")

    # ---- receive side -------------------------------------------------------------------------------
    def classify(self, session_id: int, seq: int, t_send_s: float, t_local_s: float, echo_seq: int = 0,
                 echo_t_s: float = 0.0) -> int:
        """Decide whether a well-formed record may be used; count it. Returns ``ACCEPT`` or a drop reason.

        ``echo_seq``/``echo_t_s`` are the record's echo of our stream; a new peer incarnation is adopted only
        once they pass the handshake (module docstring).
        """
        self.received += 1
        if session_id != self.session_id:
            self.foreign += 1
            return FOREIGN
        inc = seq >> 32
        if inc != self.peer_incarnation:
            if self.peer_incarnation < 0:  # first contact: fresh sequence space
                self.peer_incarnation = inc
                self._last_seq = -1
                self._window = 0
            else:
                r = self._retired
                for k in range(self._n_retired):
                    if r[k] == inc:
                        return self._old(t_local_s)
                if not self._handshake(inc, seq, t_send_s, t_local_s, echo_seq, echo_t_s):
                    self.handshake += 1
                    return HANDSHAKE
                self._adopt(inc)
        if seq <= self._last_seq:
            back = self._last_seq - seq
            if back < 64 and (self._window >> back) & 1:
                self.duplicates += 1
                return DUPLICATE
            if back < 64:
                self._window |= 1 << back
                if self.lost > 0:  # it was counted lost when the gap opened; it did arrive, late
                    self.lost -= 1
            self.reordered += 1
            return REORDERED
        if self._last_seq >= 0:
            gap = seq - self._last_seq - 1
            self.lost += gap
            self._window = ((self._window << (gap + 1)) | 1) & 0xFFFFFFFFFFFFFFFF if gap < 64 else 1
        else:
            self._window = 1
        self._last_seq = seq
        self.last_rx_seq = seq
        self.last_rx_t_send_s = t_send_s
        self.last_rx_t_local_s = t_local_s
        if self.offset.valid:
            one_way = t_local_s - (t_send_s - self.offset.theta_s)
            self._one_way_s[self._n_one_way % self._cap] = one_way
            self._n_one_way += 1
            if one_way > self.stale_after_s:
                self.stale += 1
                return STALE
        else:
            self.unchecked_age += 1
        self.accepted += 1
        return ACCEPT

    def _old(self, t_local_s: float) -> int:
        """Count a record of a retired incarnation; latch ``locked_out`` if that peer keeps sending."""
        self.old_session += 1
        if t_local_s - self._old_last_t > self.lockout_after_s:
            self._old_first_t = t_local_s  # a new streak
        self._old_last_t = t_local_s
        if not self.locked_out and t_local_s - self._old_first_t > self.lockout_after_s:
            self.locked_out = True
            self.lockouts += 1
        return OLD_SESSION

    def _handshake(self, inc: int, seq: int, t_send_s: float, t_local_s: float, echo_seq: int,
                   echo_t_s: float) -> bool:
        """Advance the candidate ``inc``'s handshake by one record; True when it is complete."""
        if inc != self._cand:
            self._cand = inc
            self._cand_n = 0
            self._cand_seq = -1
            self._cand_rtt = float("inf")
        rtt = t_local_s - echo_t_s
        good = (seq > self._cand_seq and echo_seq != 0 and (echo_seq >> 32) == self.own_incarnation
                and echo_seq <= self.last_sent_seq and 0.0 <= rtt <= 2.0 * self.stale_after_s
                and t_send_s == t_send_s)
        if seq > self._cand_seq:
            self._cand_seq = seq
            self._cand_rx_seq = seq  # answer it: our next echo names this record
            self._cand_rx_t_send = t_send_s
            self._cand_rx_t_local = t_local_s
        if not good:
            self._cand_n = 0
            self._cand_rtt = float("inf")
            return False
        self._cand_n += 1
        if rtt < self._cand_rtt:
            self._cand_rtt = rtt
            self._cand_t_send = t_send_s
            self._cand_t_local = t_local_s
        return self._cand_n >= HANDSHAKE_RECORDS

    def _adopt(self, inc: int) -> None:
        """Switch to the candidate ``inc``: retire the old peer, fresh sequence space, offset from the handshake."""
        self._retired[self._retire_i] = self.peer_incarnation
        self._retire_i = (self._retire_i + 1) % _RETIRED
        self._n_retired = min(self._n_retired + 1, _RETIRED)
        self.peer_restarts += 1
        self.peer_incarnation = inc
        self._last_seq = -1
        self._window = 0
        self.offset.reset()  # the new run's clock origin: seeded from its best handshake round trip
        self.offset.add(self._cand_rtt, self._cand_t_send, self._cand_t_local)
        self._last_echo_seq = -1
        self._cand = -1
        self._cand_n = 0

    def on_echo(self, echo_seq: int, echo_t_s: float, t_send_remote_s: float, t_local_s: float) -> None:
        """Account the round trip closed by an accepted record echoing our ``echo_seq``."""
        if echo_seq == 0 or (echo_seq >> 32) != self.own_incarnation or echo_seq <= self._last_echo_seq:
            return
        self._last_echo_seq = echo_seq
        rtt = t_local_s - echo_t_s
        if rtt < 0.0:
            return
        self._rtt_s[self._n_rtt % self._cap] = rtt
        self._n_rtt += 1
        self.offset.add(rtt, t_send_remote_s, t_local_s)

    # ---- send side ----------------------------------------------------------------------------------
    def echo_for_send(self, t_local_s: float) -> tuple[int, float]:
        """(echo_seq, echo_t_s) to put on an outgoing record: the newest received, advanced by its hold time."""
        if self._cand >= 0 and t_local_s - self._cand_rx_t_local <= self.stale_after_s:
            # a handshake is running (the candidate sent recently): answer the candidate
            return self._cand_rx_seq, self._cand_rx_t_send + (t_local_s - self._cand_rx_t_local)
        if self._last_seq < 0:
            return 0, 0.0
        return self.last_rx_seq, self.last_rx_t_send_s + (t_local_s - self.last_rx_t_local_s)

    # ---- report -------------------------------------------------------------------------------------
    def summary(self) -> dict:
        """All counters and latency percentiles (µs); for ``summary.json``, not for the hot path."""
        k1 = min(self._n_one_way, self._cap)
        k2 = min(self._n_rtt, self._cap)
        one_way = _pct(self._one_way_s[:k1] * 1e6)
        rtt = _pct(self._rtt_s[:k2] * 1e6)
        return {
            "sent": self.sent, "send_errors": self.send_errors, "received": self.received,
            "accepted": self.accepted, "lost": self.lost, "reordered": self.reordered, "stale": self.stale,
            "duplicates": self.duplicates, "malformed": self.malformed, "foreign_session": self.foreign,
            "old_session": self.old_session, "unchecked_age": self.unchecked_age,
            "peer_restarts": self.peer_restarts, "handshake": self.handshake,
            "peer_locked_out": self.locked_out, "lockouts": self.lockouts,
            "latency_one_way_us": one_way, "round_trip_us": rtt,
            "clock_offset_s": self.offset.theta_s if self.offset.valid else None,
            "clock_offset_best_rtt_us": self.offset.best_rtt_s * 1e6 if self.offset.valid else None,
            "stale_after_s": self.stale_after_s,
        }
