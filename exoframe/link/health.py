"""Link health: what each station learns about the stream it receives, and the clock offset to the other host.

Every received record passes :meth:`LinkHealth.classify`, which decides whether the station may use it and
counts why not. Sequence numbers carry the sender's *incarnation* in their upper 32 bits (see
:func:`make_incarnation`), so a restarted sender keeps increasing and a record from an older run of the
other station is recognisable as such.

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

import time

import numpy as np

# classify() results
ACCEPT = 0
MALFORMED = 1  # wrong size / magic / version / kind (counted by the caller, which parses)
FOREIGN = 2  # session id of another session
OLD_SESSION = 3  # an older incarnation of the sender
DUPLICATE = 4
REORDERED = 5  # older than the newest already received (arrived out of order)
STALE = 6  # older than the staleness bound by the offset-corrected clock

_SEQ_MASK = (1 << 32) - 1
#: incarnation epoch (2023-11-14T22:13:20Z) so 0.1-s units fit 32 bits until 2037
_EPOCH_NS = 1_700_000_000 * 10**9


def make_incarnation(now_s: float | None = None) -> int:
    """A 32-bit number that increases between runs of a station: wall time in 0.1 s since 2023-11-14."""
    t_ns = time.time_ns() if now_s is None else round(now_s * 1e9)
    return ((t_ns - _EPOCH_NS) // 100_000_000) & _SEQ_MASK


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
                 offset_window: int = 512) -> None:
        if not stale_after_s > 0.0:
            raise ValueError(f"stale_after_s must be > 0 s, got {stale_after_s}")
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

    # ---- receive side -------------------------------------------------------------------------------
    def classify(self, session_id: int, seq: int, t_send_s: float, t_local_s: float) -> int:
        """Decide whether a well-formed record may be used; count it. Returns ``ACCEPT`` or a drop reason."""
        self.received += 1
        if session_id != self.session_id:
            self.foreign += 1
            return FOREIGN
        inc = seq >> 32
        if inc != self.peer_incarnation:
            if inc < self.peer_incarnation:
                self.old_session += 1
                return OLD_SESSION
            if self.peer_incarnation >= 0:
                self.peer_restarts += 1
            # a new run of the other station: fresh sequence space and clock origin
            self.peer_incarnation = inc
            self._last_seq = -1
            self._window = 0
            self.offset.reset()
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
            "peer_restarts": self.peer_restarts,
            "latency_one_way_us": one_way, "round_trip_us": rtt,
            "clock_offset_s": self.offset.theta_s if self.offset.valid else None,
            "clock_offset_best_rtt_us": self.offset.best_rtt_s * 1e6 if self.offset.valid else None,
            "stale_after_s": self.stale_after_s,
        }
