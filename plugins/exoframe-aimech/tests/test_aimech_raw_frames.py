"""The driver's per-tick receive of raw SocketCAN frames (:meth:`CanBus.recv_frames`): one read per datagram into a
reused buffer, what is not classic frames dropped, python-can's ``recv`` where the interface has no frame socket,
and the driver decoding the records as it decoded python-can messages (error frames counted, never decoded)."""

from __future__ import annotations

import socket
import sys
import threading
import uuid
from pathlib import Path

import can
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from aimech_helpers import FITS, sim_config  # noqa: E402
from test_aimech_guards import ELBOW, elbow_feedback_bytes  # noqa: E402

from exoframe_aimech import can_bus  # noqa: E402
from exoframe_aimech.can_bus import FRAME_SIZE, CanBus, frame_socket  # noqa: E402
from exoframe_aimech.config import BusConfig  # noqa: E402
from exoframe_aimech.driver import AimechDriver  # noqa: E402
from exoframe_aimech.loopback_bus import CAN_ERR_FLAG, INTERFACE, LoopbackBus, pack_frame  # noqa: E402
from exoframe_aimech.motor_sim import MotorSimulator  # noqa: E402

DT = 0.002


def _frames(n: int) -> list[can.Message]:
    return [can.Message(arbitration_id=(0x2000000 | (i << 8) | 0xFD) if i % 2 else 0x11 + i,
                        is_extended_id=bool(i % 2), data=bytes((i, 7, 0x5A, 1, 2, 3, 4, i))[: 8 - (i % 2)])
            for i in range(n)]


@pytest.fixture
def link():
    """A simulator-side loopback end and the driver's CanBus on it (the raw path), introduced to each other."""
    server = LoopbackBus(None)
    bus = CanBus(BusConfig(name="a", interface=INTERFACE, channel=str(server.port)))
    bus.send((0x1, False, b"\x00"))  # the answering end replies to whoever spoke last
    assert server.recv(1.0) is not None
    yield server, bus
    bus.close()
    server.shutdown()


def test_a_datagram_of_frames_lands_in_rx_as_the_records_sent(link):
    server, bus = link
    assert bus.raw_socket is not None
    sent = _frames(3)
    server.send_burst(sent)
    assert bus.recv_frames(1.0) == 3
    assert bytes(bus.rx[:3 * FRAME_SIZE]) == b"".join(pack_frame(m) for m in sent)
    assert bus.recv_frames(0.0) == 0 and bus.recv_frames(0.02) == 0  # nothing more, with or without a wait


def test_what_is_not_whole_classic_frames_is_dropped_and_the_wait_goes_on(link):
    server, bus = link
    peer = server._peer
    good = _frames(2)
    for timeout in (0.0, 1.0):  # queued already (a drain), or waited for
        server._sock.sendto(bytes(72), peer)  # a CAN FD frame's record (canfd_frame, 72 bytes): not ours
        server._sock.sendto(b"", peer)
        server.send(good[int(timeout)])
        assert bus.recv_frames(timeout) == 1 and bytes(bus.rx[:FRAME_SIZE]) == pack_frame(good[int(timeout)])
    assert bus.bad_datagrams == 4 and bus.recv_frames(0.0) == 0


def test_frames_a_recv_left_of_a_burst_come_first(link):
    server, bus = link
    sent = _frames(4)
    server.send_burst(sent[:3])
    server.send(sent[3])
    first = bus.recv(1.0)  # python-can's path (start-up's) takes one frame of the burst
    assert (first.arbitration_id, bytes(first.data)) == (sent[0].arbitration_id, bytes(sent[0].data))
    assert bus.recv_frames(0.0) == 2 and bytes(bus.rx[:2 * FRAME_SIZE]) == pack_frame(sent[1]) + pack_frame(sent[2])
    assert bus.recv_frames(1.0) == 1 and bytes(bus.rx[:FRAME_SIZE]) == pack_frame(sent[3])


def test_an_interface_without_a_frame_socket_goes_through_python_can():
    tag = uuid.uuid4().hex[:8]
    bus = CanBus(BusConfig(name="v", interface="virtual", channel=f"raw-{tag}"))
    peer = can.Bus(interface="virtual", channel=f"raw-{tag}", receive_own_messages=False)
    try:
        assert bus.raw_socket is None
        err = can.Message(arbitration_id=0x14, is_extended_id=False, is_error_frame=True, data=bytes(8))
        peer.send(can.Message(arbitration_id=0x14, is_extended_id=False, is_fd=True, data=bytes(64)))  # skipped
        peer.send(err)
        assert bus.recv_frames(1.0) == 1
        assert bytes(bus.rx[:FRAME_SIZE]) == pack_frame(err)
        assert int.from_bytes(bus.rx[:4], "little") & CAN_ERR_FLAG  # the caller sees the flag and drops it
        assert bus.recv_frames(0.0) == 0 and bus.bad_datagrams == 1
    finally:
        peer.shutdown()
        bus.close()


def test_socketcan_frames_are_read_from_its_raw_socket_and_nothing_else_is(monkeypatch):
    """python-can's SocketCAN bus keeps its CAN_RAW socket as ``socket``; no SocketCAN here, so a stand-in
    carries a real datagram socket: the one the per-tick read then uses (on a little-endian host, whose id word
    the records' little-endian layout reads)."""
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
    try:
        standin = type("SocketcanBus", (), {"socket": a})()
        assert frame_socket(standin, "socketcan") is a
        assert frame_socket(standin, "pcan") is None  # another interface's attribute of that name is not taken
        assert frame_socket(type("X", (), {"socket": "not a socket"})(), "socketcan") is None
        monkeypatch.setattr(can_bus, "HOST_LITTLE_ENDIAN", False)  # the kernel's struct in big-endian order
        assert frame_socket(standin, "socketcan") is None
    finally:
        a.close()
        b.close()


@pytest.fixture
def loop_rig():
    """The in-process simulator serving loopback buses, the driver on them: the raw receive path, with the
    simulator's fault injection at hand."""
    cfg = sim_config()
    ends = {b.name: LoopbackBus(None) for b in cfg.buses}
    sim = MotorSimulator(cfg, DT).start(buses=ends)
    dcfg = cfg.model_copy(update={"buses": [b.model_copy(update={"interface": INTERFACE,
                                                                  "channel": str(ends[b.name].port)})
                                            for b in cfg.buses]})
    drv = AimechDriver(dcfg, DT, FITS)
    try:
        drv.start()
        yield sim, drv
    finally:
        drv.close()
        sim.close()


def test_the_driver_decodes_the_records_as_the_motors_report_and_drops_error_frames(loop_rig):
    sim, drv = loop_rig
    assert all(b.raw_socket is not None for b in drv.buses.values())
    for k in range(5):
        drv.write(np.zeros(7))
        drv.read(k * DT)
    assert drv.fault is None and sum(j.missed_total for j in drv.joints) == 0
    for jc in drv.joints:  # the reading is the motor's state through the joint's direction, gear and offset
        m = sim.motor(jc.index)
        assert drv.q_rad[jc.index] == pytest.approx(jc.joint_q(m.q), abs=1e-3)
    assert np.all(np.isfinite(drv.arm_lengths_m))  # the ADC node's frames decoded too
    q_before = drv.q_rad[ELBOW]
    sim.inject("elbow_flexion", "error_frame", count=3, data=elbow_feedback_bytes())  # instead of its replies
    for k in range(3):
        drv.write(np.zeros(7))
        drv.read(0.1 + k * DT)
        assert abs(drv.q_rad[ELBOW] - q_before) < 0.05  # the error frame's body (12.5 rad) never decoded
    assert drv.buses["dm"].error_frames == 3 and drv.joints[ELBOW].missed == 3 and drv.fault is None


def test_the_bench_times_the_receive_both_ways_against_the_simulator_process():
    """``exoframe bench``'s driver entry, short: both receive paths answer every reply (the numbers are the
    benchmark's to report, not this test's)."""
    from exoframe_aimech.bench import bench_driver_tick

    r = bench_driver_tick(100)
    assert r["receive_path"] == "raw frames" and r["missed_replies"] == 0
    assert r["read_cpu_raw_alternating"]["n"] == r["read_cpu_python_can"]["n"] == 50
    assert 0 < r["read_cpu"]["p50_us"] <= r["driver_cpu"]["p50_us"] <= r["wall"]["p50_us"]


def test_a_drain_through_a_flood_of_bad_datagrams_stops_and_the_next_read_goes_on(link):
    from exoframe_aimech.can_bus import MAX_BAD_IN_A_DRAIN

    server, bus = link
    good = _frames(1)[0]
    for _ in range(MAX_BAD_IN_A_DRAIN + 5):
        server._sock.sendto(bytes(72), server._peer)
    server.send(good)
    assert bus.recv_frames(0.0) == 0 and bus.bad_datagrams == MAX_BAD_IN_A_DRAIN + 1  # bounded, not endless
    assert bus.recv_frames(0.0) == 1 and bytes(bus.rx[:FRAME_SIZE]) == pack_frame(good)
    assert bus.bad_datagrams == MAX_BAD_IN_A_DRAIN + 5


def test_a_refused_earlier_send_does_not_end_the_wait_for_the_reply():
    """A send to the peer's port while nothing listened there leaves an ICMP error on the socket; the next read
    raises it. The wait goes on for the reply instead of returning empty (replies counted missed)."""
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()  # nobody on the port now
    bus = CanBus(BusConfig(name="a", interface=INTERFACE, channel=str(port)))
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        bus.send((0x1, False, b"\x00"))  # refused: the error waits on the bus's socket
        peer.bind(("127.0.0.1", port))
        good = _frames(1)[0]
        reply = threading.Timer(0.05, peer.sendto, (pack_frame(good), ("127.0.0.1", bus.bus.port)))
        reply.start()
        assert bus.recv_frames(2.0) == 1 and bytes(bus.rx[:FRAME_SIZE]) == pack_frame(good)
        reply.join()
    finally:
        peer.close()
        bus.close()


def test_python_cans_path_keeps_one_deadline_across_skipped_frames():
    """A skipped CAN FD frame does not restart the wait: the next receive gets what is left of it."""
    tag = uuid.uuid4().hex[:8]
    bus = CanBus(BusConfig(name="v", interface="virtual", channel=f"dl-{tag}"))
    peer = can.Bus(interface="virtual", channel=f"dl-{tag}", receive_own_messages=False)
    asked = []
    recv = bus.bus.recv

    def recording_recv(timeout=None):
        asked.append(timeout)
        return recv(timeout=timeout)

    bus.bus.recv = recording_recv
    fd = can.Message(arbitration_id=0x14, is_extended_id=False, is_fd=True, data=bytes(8))
    later = threading.Timer(0.1, peer.send, (fd,))
    try:
        later.start()
        assert bus.recv_frames(0.3) == 0 and bus.bad_datagrams == 1
        assert asked[0] == 0.3 and asked[1] <= 0.3 - 0.05, asked  # 0.1 s of the wait was spent before the FD frame
    finally:
        later.join()
        peer.shutdown()
        bus.close()
