"""The bus layer: python-can buses opened from :class:`BusConfig`, and request/reply helpers for start-up."""

from __future__ import annotations

import time
from typing import Callable

import can

from exoframe.exceptions import ExoframeError
from exoframe_aimech import loopback_bus
from exoframe_aimech.config import BusConfig


class BusError(ExoframeError, RuntimeError):
    """A bus that cannot be opened or written; the message names the bus, interface and channel."""


class CanBus:
    """One configured CAN bus. ``send`` takes codec frames ``(arbitration_id, is_extended, data)``."""

    def __init__(self, cfg: BusConfig) -> None:
        self.cfg = cfg
        self.name = cfg.name
        try:
            if cfg.interface == loopback_bus.INTERFACE:  # this plugin's own: a simulator process's end
                self.bus = loopback_bus.LoopbackBus(cfg.channel)
            else:
                kwargs = {"receive_own_messages": False} if cfg.interface == "virtual" else {"bitrate": cfg.bitrate}
                self.bus = can.Bus(interface=cfg.interface, channel=cfg.channel, **kwargs)
        except Exception as err:  # python-can raises many types (OSError, CanInterfaceNotImplementedError, ...)
            raise BusError(f"bus {cfg.name}: cannot open {cfg.interface}:{cfg.channel} at {cfg.bitrate} bit/s: "
                           f"{type(err).__name__}: {err}") from None
        #: the interface sends several frames at once (the simulator's loopback bus: one datagram)
        self.bursts = callable(getattr(self.bus, "send_burst", None))
        self.tx_errors = 0
        self.frames_sent = 0
        self.frames_received = 0
        self.error_frames = 0
        self.remote_frames = 0

    def describe(self) -> str:
        """``name (interface:channel)``."""
        return f"{self.name} ({self.cfg.interface}:{self.cfg.channel})"

    def send(self, frame: tuple[int, bool, bytes]) -> bool:
        """Send one frame; returns False (and counts a tx error) when the interface refuses it."""
        arb, ext, data = frame
        try:
            self.bus.send(can.Message(arbitration_id=arb, is_extended_id=ext, data=data), timeout=0.01)
            self.frames_sent += 1
            return True
        except can.CanError:
            self.tx_errors += 1
            return False

    def send_message(self, msg: can.Message) -> bool:
        """Send a preallocated message (the per-tick path: the caller rewrites its id and data in place).

        python-can's interfaces turn the message into their own frame at ``send`` (SocketCAN packs a
        ``can_frame``, ``virtual`` sends a copy, the loopback bus packs into its own buffer), so one message
        per joint serves every tick. Returns False (and counts a tx error) when the interface refuses it.
        """
        try:
            self.bus.send(msg, timeout=0.01)
            self.frames_sent += 1
            return True
        except can.CanError:
            self.tx_errors += 1
            return False

    def send_burst(self, msgs: list[can.Message]) -> bool:
        """Send ``msgs`` (preallocated, as for :meth:`send_message`) in one write where the interface takes
        several frames at once (:attr:`bursts`), else one by one; True when all went out."""
        if not self.bursts:
            ok = True
            for m in msgs:
                ok = self.send_message(m) and ok
            return ok
        try:
            self.bus.send_burst(msgs)
            self.frames_sent += len(msgs)
            return True
        except can.CanError:
            self.tx_errors += 1
            return False

    def send_or_raise(self, frame: tuple[int, bool, bytes], what: str) -> None:
        """Send during start-up / tools, where a refused frame is an error."""
        if not self.send(frame):
            raise BusError(f"bus {self.describe()}: could not send {what} (is the bus up and terminated?)")

    def recv(self, timeout: float) -> can.Message | None:
        """One received data frame or None after ``timeout`` s.

        Error frames (``is_error_frame``: a controller's error report, whose id and data are no reply) and
        remote frames (``is_remote_frame``: a request, no data) are counted in ``error_frames`` /
        ``remote_frames`` and dropped here, before anything decodes them; the wait goes on for a data frame
        until ``timeout``.
        """
        msg = self.bus.recv(timeout=timeout)
        if msg is None:
            return None
        if msg.is_error_frame or msg.is_remote_frame:
            return self._skip_non_data(msg, timeout)
        self.frames_received += 1
        return msg

    def _skip_non_data(self, msg: can.Message, timeout: float) -> can.Message | None:
        """Count and drop ``msg`` and any further error / remote frames; the next data frame or None."""
        deadline = time.monotonic() + timeout
        while msg is not None:
            if msg.is_error_frame:
                self.error_frames += 1
            elif msg.is_remote_frame:
                self.remote_frames += 1
            else:
                self.frames_received += 1
                return msg
            msg = self.bus.recv(timeout=max(0.0, deadline - time.monotonic()))
        return None

    def drain(self) -> int:
        """Discard everything queued; returns the number of frames dropped."""
        n = 0
        while self.bus.recv(timeout=0.0) is not None:
            n += 1
        return n

    def request(self, frame: tuple[int, bool, bytes], match: Callable[[can.Message], bool], timeout_s: float,
                what: str, on_other: Callable[[can.Message], None] | None = None) -> can.Message | None:
        """Send ``frame`` and wait up to ``timeout_s`` for a frame ``match`` accepts (others go to ``on_other``)."""
        self.send_or_raise(frame, what)
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            msg = self.recv(remaining)
            if msg is None:
                return None
            if match(msg):
                return msg
            if on_other is not None:
                on_other(msg)

    def collect(self, duration_s: float, handle: Callable[[can.Message], None]) -> None:
        """Pass every frame arriving during ``duration_s`` to ``handle``."""
        deadline = time.monotonic() + duration_s
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return
            msg = self.recv(remaining)
            if msg is not None:
                handle(msg)

    def close(self) -> None:
        """Release the interface (never raises)."""
        try:
            self.bus.shutdown()
        except Exception:  # noqa: BLE001 - closing must not raise on an exit path
            pass
