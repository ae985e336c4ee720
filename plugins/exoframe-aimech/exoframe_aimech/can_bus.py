"""The bus layer: python-can buses opened from :class:`BusConfig`, request/reply helpers for start-up, and the
per-tick receive of raw SocketCAN frames (:meth:`CanBus.recv_frames`)."""

from __future__ import annotations

import select
import socket
import sys
import time
from typing import Callable

import can

from exoframe.exceptions import ExoframeError
from exoframe_aimech import loopback_bus
from exoframe_aimech.config import BusConfig


class BusError(ExoframeError, RuntimeError):
    """A bus that cannot be opened or written; the message names the bus, interface and channel."""


#: size of one classic SocketCAN ``struct can_frame`` record, bytes (:data:`loopback_bus.FRAME`)
FRAME_SIZE = loopback_bus.FRAME.size
#: the host stores SocketCAN's id word little-endian, as :data:`loopback_bus.FRAME` reads it (the kernel's
#: struct is in host order: on a big-endian host SocketCAN's frames come through python-can instead)
HOST_LITTLE_ENDIAN = sys.byteorder == "little"
#: a drain (``recv_frames(0)``) stops after this many datagrams in a row that were no classic frames
MAX_BAD_IN_A_DRAIN = 64


def frame_socket(bus: can.BusABC, interface: str) -> socket.socket | None:
    """The datagram socket that delivers ``bus``'s frames as SocketCAN ``struct can_frame`` records, or None.

    SocketCAN's raw socket (python-can's ``socketcan`` interface, its ``socket``) delivers one record per frame;
    the simulator's loopback bus one or more per datagram. Reading them there costs about a quarter of
    python-can's ``recv`` per frame (no ``Message``, no timestamp ancillary data, no wrapper layers), which is the
    driver's per-tick receive. Any other interface (``virtual``, a vendor's adapter library) has no such
    socket: its frames come through python-can's ``recv``.
    """
    if isinstance(bus, loopback_bus.LoopbackBus):
        return bus._sock
    sock = getattr(bus, "socket", None) if interface == "socketcan" and HOST_LITTLE_ENDIAN else None
    return sock if isinstance(sock, socket.socket) else None


class CanBus:
    """One configured CAN bus. ``send`` takes codec frames ``(arbitration_id, is_extended, data)``.

    Per tick the driver receives with :meth:`recv_frames` into :attr:`rx`; start-up and the tools use
    :meth:`recv` / :meth:`request` (python-can ``Message`` objects).
    """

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
            hint = ""
            if cfg.interface == "socketcan":  # no such CAN interface here: the simulated device needs none
                hint = ("; no SocketCAN bus on this machine? run the motor simulator instead: --profile aimech-sim "
                        "(the shipped profiles/aimech-sim.toml, virtual buses)")
            raise BusError(f"bus {cfg.name}: cannot open {cfg.interface}:{cfg.channel} at {cfg.bitrate} bit/s: "
                           f"{type(err).__name__}: {err}{hint}") from None
        #: the interface sends several frames at once (the simulator's loopback bus: one datagram)
        self.bursts = callable(getattr(self.bus, "send_burst", None))
        self._frame_socket = frame_socket(self.bus, cfg.interface)
        #: the socket :meth:`recv_frames` reads raw frames from (None: python-can's ``recv``)
        self.raw_socket: socket.socket | None = None
        self._buffered = None
        self.use_raw_frames(True)
        #: the frames :meth:`recv_frames` received last, ``struct can_frame`` records back to back (reused)
        self.rx = bytearray(loopback_bus.MAX_BURST * FRAME_SIZE)
        self.bad_datagrams = 0  # raw reads that were no whole number of classic frames (e.g. a CAN FD frame)
        self.tx_errors = 0
        self.frames_sent = 0
        self.frames_received = 0
        self.error_frames = 0
        self.bus_off_reports = 0  # error frames reporting bus-off (CAN_ERR_BUSOFF: exoframe_aimech.can_diagnostics)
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

    def use_raw_frames(self, on: bool) -> bool:
        """Receive per tick from the interface's frame socket (``on``, the default where it has one) or through
        python-can's ``recv`` (the benchmark compares the two); True when the raw path is now in use."""
        self.raw_socket = self._frame_socket if on else None
        self._buffered = getattr(self.bus, "take_buffered", None) if self.raw_socket is not None else None
        return self.raw_socket is not None

    def recv_frames(self, timeout: float) -> int:
        """Receive the next frames into :attr:`rx`; how many ``struct can_frame`` records are there (16 bytes
        each: id word with the EFF / RTR / ERR flags, length, pad, 8 data bytes), 0 when none came within
        ``timeout`` s (0: do not wait).

        Error and remote frames are passed on as received (their flags are in the id word): the caller counts
        and drops them. From the raw socket (:attr:`raw_socket`) one read is one datagram: one frame on
        SocketCAN, up to :data:`loopback_bus.MAX_BURST` from the simulator's loopback bus; anything else is
        read through python-can's ``recv`` and written into :attr:`rx` as one record.
        """
        sock = self.raw_socket
        deadline = time.monotonic() + timeout if timeout > 0 else 0.0
        if sock is None:
            while True:
                msg = self.bus.recv(timeout=timeout)
                if msg is None:
                    return 0
                if not msg.is_fd and len(msg.data) <= 8:
                    loopback_bus.pack_into(self.rx, 0, msg)
                    return 1
                self.bad_datagrams += 1  # a CAN FD frame: none of the motors' frames; the wait goes on
                timeout = max(0.0, deadline - time.monotonic())
        rx = self.rx
        if self._buffered is not None:  # frames start-up's recv() left of the loopback bus's last datagram
            k = self._buffered(rx)
            if k:
                return k
        bad = 0
        while True:
            try:
                n = sock.recv_into(rx, 0, socket.MSG_DONTWAIT)
            except BlockingIOError:
                left = deadline - time.monotonic() if timeout > 0 else 0.0
                if left <= 0 or not select.select((sock,), (), (), left)[0]:
                    return 0
                continue
            except ConnectionRefusedError:  # an earlier send found the loopback peer's port closed: wait on
                n = 0
            else:
                if n and not n % FRAME_SIZE:
                    return n // FRAME_SIZE
                self.bad_datagrams += 1  # no whole number of classic frames: dropped, and the read goes on
            bad += 1
            if timeout > 0:  # a wait reads on until its deadline
                if time.monotonic() >= deadline:
                    return 0
            elif bad > MAX_BAD_IN_A_DRAIN:  # a drain through what is queued, bounded should bad datagrams keep coming
                return 0

    def _skip_non_data(self, msg: can.Message, timeout: float) -> can.Message | None:
        """Count and drop ``msg`` and any further error / remote frames; the next data frame or None."""
        deadline = time.monotonic() + timeout
        while msg is not None:
            if msg.is_error_frame:
                self.error_frames += 1
                if msg.arbitration_id & 0x40:  # CAN_ERR_BUSOFF
                    self.bus_off_reports += 1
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
