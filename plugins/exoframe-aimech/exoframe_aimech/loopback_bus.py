"""A python-can bus over a UDP socket pair on 127.0.0.1: the driver and a motor simulator in another process.

python-can's ``virtual`` interface does not cross processes, and its ``udp_multicast`` one joins a multicast
group every process on the host shares (another user's run on the same group would answer). This bus is point
to point: one end binds ``127.0.0.1`` on a free port and answers whoever sent it the last frame; the other end
connects to that port. Nothing leaves the loopback interface (both addresses are 127.0.0.1; no multicast).

Each datagram is one classic CAN frame in SocketCAN's ``struct can_frame`` layout (16 bytes: the 32-bit id
word with the EFF / RTR / ERR flag bits, the length, three pad bytes, eight data bytes), so what crosses is the
frame the motors' protocols define, id, flags and payload, and nothing else; or (:meth:`LoopbackBus.send_burst`)
up to :data:`MAX_BURST` such frames back to back, received one by one in their order: what a CAN adapter hands
its host when several frames came in since the last read, so the host wakes once for them.
"""

from __future__ import annotations

import select
import socket
import struct
import time

import can

#: SocketCAN id-word flags
CAN_EFF_FLAG = 0x80000000
CAN_RTR_FLAG = 0x40000000
CAN_ERR_FLAG = 0x20000000
CAN_EFF_MASK = 0x1FFFFFFF
CAN_SFF_MASK = 0x7FF
#: a SocketCAN ``struct can_frame``: id word, length, 3 pad bytes, 8 data bytes
FRAME = struct.Struct("<IB3x8s")
#: most frames one datagram carries (:meth:`LoopbackBus.send_burst`)
MAX_BURST = 16
LOOPBACK = "127.0.0.1"
#: the interface name a bus configuration uses for this bus (channel: the simulator's port)
INTERFACE = "aimech-udp-loopback"


def pack_frame(msg: can.Message) -> bytes:
    """``msg`` as a 16-byte SocketCAN ``can_frame``."""
    cid = msg.arbitration_id & (CAN_EFF_MASK if msg.is_extended_id else CAN_SFF_MASK)
    if msg.is_extended_id:
        cid |= CAN_EFF_FLAG
    if msg.is_remote_frame:
        cid |= CAN_RTR_FLAG
    if msg.is_error_frame:
        cid |= CAN_ERR_FLAG
    data = bytes(msg.data)
    if len(data) > 8:
        raise can.CanError(f"classic CAN carries at most 8 data bytes, got {len(data)}")
    return FRAME.pack(cid, msg.dlc if msg.is_remote_frame else len(data), data.ljust(8, b"\0"))


def pack_into(buf: bytearray, offset: int, msg: can.Message) -> None:
    """:func:`pack_frame` into ``buf`` at ``offset`` (no bytes object built; '8s' pads short data with zeros)."""
    cid = msg.arbitration_id
    ext = msg.is_extended_id
    cid &= CAN_EFF_MASK if ext else CAN_SFF_MASK
    if ext:
        cid |= CAN_EFF_FLAG
    if msg.is_remote_frame:
        cid |= CAN_RTR_FLAG
    if msg.is_error_frame:
        cid |= CAN_ERR_FLAG
    data = msg.data
    n = len(data)
    if n > 8:
        raise can.CanError(f"classic CAN carries at most 8 data bytes, got {n}")
    FRAME.pack_into(buf, offset, cid, msg.dlc if msg.is_remote_frame else n, data)


def unpack_frame(buf: bytes, timestamp: float = 0.0, channel=None) -> can.Message:
    """A 16-byte SocketCAN ``can_frame`` as a :class:`can.Message`."""
    cid, dlc, data = FRAME.unpack(buf)
    ext = bool(cid & CAN_EFF_FLAG)
    rtr = bool(cid & CAN_RTR_FLAG)
    dlc = min(dlc, 8)
    return can.Message(timestamp=timestamp, arbitration_id=cid & (CAN_EFF_MASK if ext else CAN_SFF_MASK),
                       is_extended_id=ext, is_remote_frame=rtr, is_error_frame=bool(cid & CAN_ERR_FLAG),
                       dlc=dlc, data=None if rtr else data[:dlc], channel=channel)


class LoopbackBus(can.BusABC):
    """One end of a point-to-point CAN link over UDP on 127.0.0.1.

    Args:
        channel: the peer's port (int or decimal string) to connect to, or None to bind a free port and answer
            the last sender (the simulator's end; its port is :attr:`port`).
    """

    def __init__(self, channel=None, **kwargs) -> None:
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self._sock.bind((LOOPBACK, 0))
        self.port = self._sock.getsockname()[1]
        self._peer = None
        if channel is not None:
            self._peer = (LOOPBACK, int(channel))
            self._sock.connect(self._peer)
        self._sock.setblocking(False)
        self._tx = bytearray(MAX_BURST * FRAME.size)  # the datagram, packed in place at every send
        self._txv = memoryview(self._tx)
        self._rx = b""   # the last datagram received and the offset of its next frame not yet returned
        self._rx_off = 0
        self.channel_info = f"udp {LOOPBACK}:{self.port} -> {channel if channel is not None else 'last sender'}"
        super().__init__(channel=channel, **kwargs)

    def recv(self, timeout=None):
        """:meth:`can.BusABC.recv` without its per-frame debug log and time bookkeeping when no filters are
        set (the driver's and the simulator's case: one call per frame, every tick); with filters, python-can's
        own. Same result: the next frame or None after ``timeout`` s (None: wait)."""
        if self._filters is not None:
            return super().recv(timeout)
        off = self._rx_off
        if off:  # the rest of a burst: no system call
            buf = self._rx
            nxt = off + FRAME.size
            self._rx_off = nxt if nxt < len(buf) else 0
            return unpack_frame(buf[off:nxt])
        msg = self._recv_internal(timeout)[0]
        if msg is not None or timeout is not None and timeout <= 0:
            return msg
        end = None if timeout is None else time.monotonic() + timeout
        while True:  # a datagram that was not a frame: wait on for the rest of the timeout
            left = None if end is None else end - time.monotonic()
            if left is not None and left <= 0:
                return None
            msg = self._recv_internal(left)[0]
            if msg is not None:
                return msg

    def _recv_internal(self, timeout):
        off = self._rx_off
        if off:  # the rest of a burst: no system call
            buf = self._rx
            nxt = off + FRAME.size
            self._rx_off = nxt if nxt < len(buf) else 0
            return unpack_frame(buf[off:nxt]), False
        size = MAX_BURST * FRAME.size
        try:
            buf, addr = self._sock.recvfrom(size)
        except BlockingIOError:
            if timeout is not None and timeout <= 0:
                return None, False
            r, _, _ = select.select([self._sock], [], [], timeout)
            if not r:
                return None, False
            try:
                buf, addr = self._sock.recvfrom(size)
            except BlockingIOError:
                return None, False
        except ConnectionRefusedError:  # the peer's socket closed: nothing to read
            return None, False
        n = len(buf)
        if n == 0 or n % FRAME.size or addr[0] != LOOPBACK:
            return None, False
        if self._peer is None or self._peer != addr:
            self._peer = addr  # the answering end replies to whoever spoke last
        if n > FRAME.size:
            self._rx, self._rx_off = buf, FRAME.size
            return unpack_frame(buf[:FRAME.size]), False
        return unpack_frame(buf), False

    def send(self, msg: can.Message, timeout=None) -> None:
        """Send one frame to the peer; a peer not yet known or gone is a :class:`can.CanError`."""
        if self._peer is None:
            raise can.CanError(f"{self.channel_info}: no peer yet")
        pack_into(self._tx, 0, msg)
        try:
            self._sock.sendto(self._txv[:FRAME.size], self._peer)
        except OSError as err:
            raise can.CanError(f"{self.channel_info}: {err}") from None

    def send_burst(self, msgs) -> None:
        """Send up to :data:`MAX_BURST` frames as one datagram (received one by one, in this order)."""
        if self._peer is None:
            raise can.CanError(f"{self.channel_info}: no peer yet")
        if not 0 < len(msgs) <= MAX_BURST:
            raise can.CanError(f"{self.channel_info}: a burst carries 1 to {MAX_BURST} frames, got {len(msgs)}")
        off = 0
        for m in msgs:
            pack_into(self._tx, off, m)
            off += FRAME.size
        try:
            self._sock.sendto(self._txv[:off], self._peer)
        except OSError as err:
            raise can.CanError(f"{self.channel_info}: {err}") from None

    def send_frames(self, frames) -> None:
        """:meth:`send_burst` from the frames' fields, ``(arbitration_id, is_extended_id, data, is_error_frame)``
        each (data frames or error frames; no :class:`can.Message` built): the simulator's replies."""
        if self._peer is None:
            raise can.CanError(f"{self.channel_info}: no peer yet")
        if not 0 < len(frames) <= MAX_BURST:
            raise can.CanError(f"{self.channel_info}: a burst carries 1 to {MAX_BURST} frames, got {len(frames)}")
        off = 0
        for arb, ext, data, err in frames:
            n = len(data)
            if n > 8:
                raise can.CanError(f"classic CAN carries at most 8 data bytes, got {n}")
            cid = (arb & CAN_EFF_MASK) | CAN_EFF_FLAG if ext else arb & CAN_SFF_MASK
            if err:
                cid |= CAN_ERR_FLAG
            FRAME.pack_into(self._tx, off, cid, n, data)
            off += FRAME.size
        try:
            self._sock.sendto(self._txv[:off], self._peer)
        except OSError as err:
            raise can.CanError(f"{self.channel_info}: {err}") from None

    def take_buffered(self, into: bytearray) -> int:
        """Move the frames of a burst that :meth:`recv` has not returned yet into ``into`` (records back to
        back, from offset 0); how many (0: none). A reader switching to the raw socket calls this first, so no
        frame of a datagram half read through ``recv`` is lost."""
        off = self._rx_off
        if not off:
            return 0
        rest = self._rx[off:]
        self._rx, self._rx_off = b"", 0
        into[:len(rest)] = rest
        return len(rest) // FRAME.size

    def fileno(self) -> int:
        """The UDP socket's file descriptor (readable when a frame is waiting)."""
        return self._sock.fileno()

    def shutdown(self) -> None:
        """Close the socket."""
        super().shutdown()
        self._sock.close()
