"""In-process link: both stations in one loop and one clock; deterministic, used by tests and the demo.

Records are copied (never shared), exactly as a network would, so a station can never reach into the other
side's objects. An optional delay of whole ticks models transport latency deterministically.
"""

from __future__ import annotations

from collections import deque

from exoframe.link.base import MasterLinkEnd, SlaveLinkEnd
from exoframe.messages import MasterSample, SlaveReport


class _Channel:
    """One direction: a bounded queue of preallocated record slots with an integer-tick delay."""

    def __init__(self, factory, delay_ticks: int) -> None:
        self.delay = max(0, int(delay_ticks))
        self.slots = [factory() for _ in range(self.delay + 2)]
        self.queue: deque[int] = deque()  # indices into slots, oldest first
        self.free = list(range(len(self.slots)))
        self.sent = 0
        self.received = 0
        self.dropped = 0
        if self.delay == 0:
            # no delay: only the newest record is ever delivered, so one slot and a count of what is queued
            # (the same deliveries and counts as the queue, with one copy per record instead of two)
            self.push, self.pop_latest = self._push_now, self._pop_now
            self._latest = self.slots[0]
            self._queued = 0

    def _push_now(self, rec) -> None:
        if self._queued == len(self.slots):
            self.dropped += 1  # the oldest queued record
        else:
            self._queued += 1
        self._latest.copy_from(rec)
        self.sent += 1

    def _pop_now(self, out) -> bool:
        if not self._queued:
            return False
        out.copy_from(self._latest)
        self.received += self._queued
        self._queued = 0
        return True

    def push(self, rec) -> None:
        if not self.free:  # receiver not polling: drop the oldest (latest wins, like a real link)
            self.free.append(self.queue.popleft())
            self.dropped += 1
        i = self.free.pop()
        self.slots[i].copy_from(rec)
        self.queue.append(i)
        self.sent += 1

    def pop_latest(self, out) -> bool:
        got = False
        # records become visible after `delay` further sends; keep the newest visible one
        while len(self.queue) > self.delay:
            i = self.queue.popleft()
            out.copy_from(self.slots[i])
            self.free.append(i)
            got = True
            self.received += 1
        return got

    def stats(self) -> dict:
        return {"sent": self.sent, "received": self.received, "dropped": self.dropped, "lost": 0,
                "reordered": 0, "stale": 0, "delay_ticks": self.delay}


class InProcessLink:
    """Both ends of an in-process link: ``link.master`` and ``link.slave``."""

    def __init__(self, delay_ticks: int = 0) -> None:
        self._m2s = _Channel(MasterSample, delay_ticks)
        self._s2m = _Channel(SlaveReport, delay_ticks)
        self.master = _MasterEnd(self._m2s, self._s2m)
        self.slave = _SlaveEnd(self._m2s, self._s2m)


class _MasterEnd(MasterLinkEnd):
    def __init__(self, tx: _Channel, rx: _Channel) -> None:
        self._tx, self._rx = tx, rx
        self.silenced = False  # fault injection: drop everything this end sends

    def send_sample(self, sample: MasterSample, t_s: float) -> None:
        if not self.silenced:
            self._tx.push(sample)

    def poll_report(self, out: SlaveReport, t_s: float) -> bool:
        return self._rx.pop_latest(out)

    def stats(self) -> dict:
        return {"tx": self._tx.stats(), "rx": self._rx.stats()}


class _SlaveEnd(SlaveLinkEnd):
    def __init__(self, rx: _Channel, tx: _Channel) -> None:
        self._rx, self._tx = rx, tx
        self.silenced = False

    def send_report(self, report: SlaveReport, t_s: float) -> None:
        if not self.silenced:
            self._tx.push(report)

    def poll_sample(self, out: MasterSample, t_s: float) -> bool:
        return self._rx.pop_latest(out)

    def stats(self) -> dict:
        return {"tx": self._tx.stats(), "rx": self._rx.stats()}
