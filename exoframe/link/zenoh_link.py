"""Networked link over Zenoh: each station in its own process or host, same interface as the in-process link.

One key expression per session and direction (``<prefix>/<session>/m2s`` and ``/s2m``). Records are the fixed
binary layout of :mod:`exoframe.messages`, published express (no batching wait), at real-time priority,
dropped rather than queued under congestion: a late teleoperation sample is worth nothing.

Receiving is poll-driven: Zenoh's own thread drops arriving payloads into a bounded ring (Rust side, no GIL),
and ``poll_*`` drains it on the station's tick, so the control loop is never interrupted by a Python callback
and never waits on the GIL for one. Each record is parsed into a preallocated record; malformed,
wrong-version, other-session, older-incarnation, duplicate, out-of-order and stale records are dropped and
counted (:class:`~exoframe.link.health.LinkHealth`), and the newest accepted one is copied into the caller's.
A new peer incarnation is adopted only through the handshake of :mod:`exoframe.link.health`; a replaced peer
that keeps sending records the fault ``link_peer_locked_out`` in the station's fault log (``faults``).

The link owns the wire header: on a private copy of the station's record it writes ``session_id``, ``seq``
(``incarnation << 32 | counter``), ``t_send_s`` (= the ``t_s`` given) and the echo of the newest record
received (``echo_t_s`` advanced by how long it was held, so the other side's round trip is pure transport).
The per-record cost in Python is one payload ``bytes`` object each way, which the Zenoh binding requires.
"""

from __future__ import annotations

import time

from exoframe.link.base import MasterLinkEnd, SlaveLinkEnd
from exoframe.link.health import ACCEPT, OLD_SESSION, STALE, LinkHealth, make_incarnation
from exoframe.link.zenoh_config import LinkConfigError, ZenohLinkConfig, build_zenoh_config
from exoframe.messages import MasterSample, MessageError, SlaveReport

#: fault code recorded when a replaced peer incarnation keeps sending (locked out: two senders on one key)
LINK_PEER_LOCKED_OUT = "link_peer_locked_out"


class _ZenohEnd:
    """Shared machinery of both ends: one publisher, one polled subscriber, health, wire buffers."""

    def __init__(self, cfg: ZenohLinkConfig, tx_cls, rx_cls, tx_key: str, rx_key: str,
                 incarnation: int | None = None, faults=None) -> None:
        import zenoh

        self.cfg = cfg
        self.faults = faults  # the station's FaultLog: a locked-out peer is recorded there
        self.incarnation = make_incarnation() if incarnation is None else int(incarnation) & 0xFFFFFFFF
        self.health = LinkHealth(cfg.session_id, self.incarnation, cfg.stale_after_s)
        self._tx = tx_cls()
        self._rx = rx_cls()
        self._counter = 0
        self._seq_base = self.incarnation << 32
        self._session_id = cfg.session_id
        self._closed = False
        self._lockout_reported = False
        self._zsession = zenoh.open(build_zenoh_config(cfg))
        try:
            self._pub = self._zsession.declare_publisher(
                tx_key, congestion_control=zenoh.CongestionControl.DROP, express=True,
                priority=zenoh.Priority.REAL_TIME)
        except Exception:
            self._zsession.close()
            raise
        self._sub = None  # declared by ready(): the peer's wait_for_peer means "this station is built"
        self._ring = zenoh.handlers.RingChannel
        self._ZError = zenoh.ZError
        self.tx_key, self.rx_key = tx_key, rx_key

    def ready(self) -> None:
        """Start receiving: declare the subscriber, which tells the peer this station is ready.

        Called by :meth:`wait_for_peer`, or by the first poll. Until then the other station's
        :meth:`wait_for_peer` keeps waiting, so neither side starts ticking while the other is still loading
        its plugins (a pybullet scene, a URDF) and its first samples are not lost into a station that is
        not polling yet.
        """
        if self._sub is None and not self._closed:
            self._sub = self._zsession.declare_subscriber(self.rx_key, self._ring(self.cfg.rx_capacity))

    # hot path --------------------------------------------------------------------------------------------
    def _send(self, rec, t_s: float) -> None:
        tx = self._tx
        tx.copy_from(rec)
        self._counter += 1
        tx.session_id = self._session_id
        tx.seq = self._seq_base | (self._counter & 0xFFFFFFFF)
        self.health.last_sent_seq = tx.seq
        tx.t_send_s = t_s
        echo_seq, echo_t = self.health.echo_for_send(t_s)
        tx.echo_seq = echo_seq
        tx.echo_t_s = echo_t
        try:
            self._pub.put(tx.to_bytes())
            self.health.sent += 1
        except self._ZError:  # session closing or transport down: the watchdogs on both sides handle it
            self.health.send_errors += 1

    def _poll(self, out, t_s: float) -> bool:
        sub, rx, h = self._sub, self._rx, self.health
        if sub is None:  # first poll without wait_for_peer(): start receiving now (one-off, tick 0)
            self.ready()
            sub = self._sub
        got = False
        while True:
            s = sub.try_recv()
            if s is None:
                return got
            try:
                rx.from_bytes(s.payload.to_bytes())
            except MessageError:
                h.received += 1
                h.malformed += 1
                continue
            verdict = h.classify(rx.session_id, rx.seq, rx.t_send_s, t_s, rx.echo_seq, rx.echo_t_s)
            if verdict == ACCEPT or verdict == STALE:
                h.on_echo(rx.echo_seq, rx.echo_t_s, rx.t_send_s, t_s)
            if verdict == ACCEPT:
                out.copy_from(rx)
                got = True
            elif verdict == OLD_SESSION and h.locked_out and not self._lockout_reported:
                self._lockout_reported = True  # once per run; the fault stays latched until a reset
                if self.faults is not None:
                    self.faults.raise_fault(
                        t_s, "link", LINK_PEER_LOCKED_OUT,
                        f"records of a replaced peer incarnation ({rx.seq >> 32:#010x}) keep arriving for more "
                        f"than {h.lockout_after_s:g} s: two senders on {self.rx_key}")

    # set-up / tear-down --------------------------------------------------------------------------------
    def wait_for_peer(self, timeout_s: float, should_stop=None) -> bool:
        """Declare this station ready, then wait until the other one is (it subscribes to our stream).

        Args:
            timeout_s: give up after this long, s.
            should_stop: optional ``should_stop() -> bool``, checked every 10 ms (a signal handler's stop
                flag): when it returns True the wait ends at once, so Ctrl-C never waits out ``timeout_s``.

        Returns:
            True if the peer is ready; False on timeout or when stopped.
        """
        self.ready()
        deadline = time.monotonic() + timeout_s
        while True:
            if self._pub.matching_status.matching:
                return True
            if should_stop is not None and should_stop():
                return False
            now = time.monotonic()
            if now >= deadline:
                return False
            time.sleep(min(0.01, deadline - now))

    def peer_connected(self) -> bool:
        """Whether some subscriber currently receives our stream."""
        return (not self._closed) and bool(self._pub.matching_status.matching)

    def stats(self) -> dict:
        """Link health (see :meth:`LinkHealth.summary`) plus what this link is."""
        d = self.health.summary()
        d.update({"link": "zenoh", "session": self.cfg.session, "session_id": self._session_id,
                  "incarnation": self.incarnation, "tx_key": self.tx_key, "rx_key": self.rx_key,
                  "security": self.cfg.security.mode, "low_latency": self.cfg.low_latency})
        return d

    def close(self) -> None:
        """Undeclare the streams and close the Zenoh session (idempotent)."""
        if self._closed:
            return
        self._closed = True
        for ent in (self._sub, self._pub):
            if ent is None:
                continue
            try:
                ent.undeclare()
            except Exception:
                pass
        self._zsession.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class ZenohMasterEnd(_ZenohEnd, MasterLinkEnd):
    """The master station's end: publishes MasterSample on ``m2s``, polls SlaveReport from ``s2m``."""

    def __init__(self, cfg: ZenohLinkConfig, incarnation: int | None = None, faults=None) -> None:
        super().__init__(cfg, MasterSample, SlaveReport, cfg.key_master_to_slave, cfg.key_slave_to_master,
                         incarnation, faults)

    def send_sample(self, sample: MasterSample, t_s: float) -> None:
        """Publish ``sample`` stamped with the wire header at station time ``t_s`` (s)."""
        self._send(sample, t_s)

    def poll_report(self, out: SlaveReport, t_s: float) -> bool:
        """Drain arrived reports; copy the newest accepted one into ``out``; True if there was one."""
        return self._poll(out, t_s)


class ZenohSlaveEnd(_ZenohEnd, SlaveLinkEnd):
    """The slave station's end: publishes SlaveReport on ``s2m``, polls MasterSample from ``m2s``."""

    def __init__(self, cfg: ZenohLinkConfig, incarnation: int | None = None, faults=None) -> None:
        super().__init__(cfg, SlaveReport, MasterSample, cfg.key_slave_to_master, cfg.key_master_to_slave,
                         incarnation, faults)

    def send_report(self, report: SlaveReport, t_s: float) -> None:
        """Publish ``report`` stamped with the wire header at station time ``t_s`` (s)."""
        self._send(report, t_s)

    def poll_sample(self, out: MasterSample, t_s: float) -> bool:
        """Drain arrived samples; copy the newest accepted one into ``out``; True if there was one."""
        return self._poll(out, t_s)


def open_zenoh_end(role: str, cfg: ZenohLinkConfig, incarnation: int | None = None, faults=None):
    """Open the ``role`` (``"master"`` or ``"slave"``) end of a Zenoh link; link faults go to ``faults``."""
    if role == "master":
        return ZenohMasterEnd(cfg, incarnation, faults)
    if role == "slave":
        return ZenohSlaveEnd(cfg, incarnation, faults)
    raise LinkConfigError(f"link role {role!r}: expected 'master' or 'slave'")
