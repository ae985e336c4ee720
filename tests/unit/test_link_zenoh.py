"""Zenoh link ends: two real Zenoh sessions in one process, peer-to-peer over TCP on 127.0.0.1 only."""

import time
import warnings

import numpy as np
import pytest

zenoh = pytest.importorskip("zenoh")

from exoframe.link.security import InsecureLinkWarning, SecurityConfig  # noqa: E402
from exoframe.link.zenoh_config import LinkConfigError, ZenohLinkConfig, build_zenoh_config, free_loopback_port  # noqa: E402
from exoframe.link.zenoh_link import ZenohMasterEnd, ZenohSlaveEnd, open_zenoh_end  # noqa: E402
from exoframe.messages import MasterSample, SlaveReport  # noqa: E402

INSECURE = SecurityConfig(mode="insecure")


def pair(session="t", **kw):
    """A connected (master, slave) pair: the slave listens, the master connects."""
    port = free_loopback_port()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InsecureLinkWarning)
        s = ZenohSlaveEnd(ZenohLinkConfig(session=session, listen=(f"127.0.0.1:{port}",), security=INSECURE, **kw))
        m = ZenohMasterEnd(ZenohLinkConfig(session=session, connect=(f"127.0.0.1:{port}",), security=INSECURE,
                                           **kw))
    s.ready()  # one thread plays both stations: declare both ready before waiting on either
    m.ready()
    assert m.wait_for_peer(5.0) and s.wait_for_peer(5.0), "stations did not find each other on loopback"
    return m, s, port


def poll_until(fn, out, timeout_s=2.0, t_of=time.perf_counter):
    deadline = time.perf_counter() + timeout_s
    while time.perf_counter() < deadline:
        if fn(out, t_of()):
            return True
        time.sleep(0.0005)
    return False


def run_handshake(m, s, sample, rx, timeout_s=5.0):
    """Both stations tick (slave reports, master samples echoing them) until the slave accepts ``m``'s sample."""
    rep = SlaveReport()
    deadline = time.perf_counter() + timeout_s
    while time.perf_counter() < deadline:
        s.send_report(SlaveReport(), time.perf_counter())
        time.sleep(0.002)
        m.poll_report(rep, time.perf_counter())
        m.send_sample(sample, time.perf_counter())
        time.sleep(0.002)
        if s.poll_sample(rx, time.perf_counter()) and rx.seq >> 32 == m.incarnation:
            return True
    return False


@pytest.fixture
def link():
    m, s, port = pair()
    yield m, s, port
    m.close()
    s.close()


def test_sample_and_report_cross_with_every_field(link):
    m, s, _ = link
    rng = np.random.default_rng(0)
    tx = MasterSample()
    tx.q_rad[:] = rng.normal(size=7)
    tx.dq_rad_s[:] = rng.normal(size=7)
    tx.ee_pos_m[:] = [0.3, -0.1, 0.5]
    tx.arm_lengths_m[:] = [0.31, 0.27]
    tx.flags = 0b101
    m.send_sample(tx, time.perf_counter())
    rx = MasterSample()
    assert poll_until(s.poll_sample, rx)
    np.testing.assert_array_equal(rx.q_rad, tx.q_rad)
    np.testing.assert_array_equal(rx.dq_rad_s, tx.dq_rad_s)
    np.testing.assert_array_equal(rx.arm_lengths_m, tx.arm_lengths_m)
    assert rx.flags == 0b101 and rx.session_id == m.cfg.session_id and (rx.seq >> 32) == m.incarnation

    rep = SlaveReport()
    rep.n_dof = 7
    rep.wrench_n[:] = [1, 2, 3, 0.1, 0.2, 0.3]
    s.send_report(rep, time.perf_counter())
    got = SlaveReport()
    assert poll_until(m.poll_report, got)
    np.testing.assert_array_equal(got.wrench_n, rep.wrench_n)
    assert got.n_dof == 7 and got.echo_seq == rx.seq  # the slave echoed the sample it had
    assert not s.poll_sample(rx, time.perf_counter())  # nothing new: False


def test_stream_at_1khz_counts_no_loss_and_measures_round_trip_and_offset(link):
    m, s, _ = link
    slave_clock_offset = 250.0  # the slave's clock reads 250 s ahead of the master's
    tx, rx, rep, got = MasterSample(), MasterSample(), SlaveReport(), SlaveReport()
    n = 400
    t_next = time.perf_counter()
    for i in range(n):
        while time.perf_counter() < t_next:
            pass
        t_next += 0.001
        tx.q_rad[0] = i
        m.send_sample(tx, time.perf_counter())
        m.poll_report(got, time.perf_counter())
        if s.poll_sample(rx, time.perf_counter() + slave_clock_offset):
            s.send_report(rep, time.perf_counter() + slave_clock_offset)
    time.sleep(0.05)
    s.poll_sample(rx, time.perf_counter() + slave_clock_offset)
    ms, ss = m.stats(), s.stats()
    assert ms["sent"] == n and rx.q_rad[0] == n - 1
    assert ss["accepted"] == n and ss["lost"] == 0 and ss["reordered"] == 0 and ss["duplicates"] == 0
    # both ends estimated the offset from round trips: master sees remote = local + 250 s, slave the reverse
    assert ms["clock_offset_s"] == pytest.approx(slave_clock_offset, abs=2e-3)
    assert ss["clock_offset_s"] == pytest.approx(-slave_clock_offset, abs=2e-3)
    # a round trip needs the slave's poll to find a new sample: on a loaded host they arrive in bursts and one
    # poll takes several (89 of 400 beside stress-ng and a real-time process; 350 at load 2), so at least 20
    assert 0 < ms["round_trip_us"]["p50"] < 50_000 and ms["round_trip_us"]["n"] >= 20
    assert ss["latency_one_way_us"]["n"] >= 20 and ss["latency_one_way_us"]["p50"] < 50_000


def test_malformed_wrong_version_foreign_and_duplicate_bytes_are_dropped_and_counted(link, raw_zenoh_peer):
    m, s, port = link
    z = raw_zenoh_peer(port)  # an intruder on the same port, no exoframe filtering
    try:
        pub = z.declare_publisher(m.cfg.key_master_to_slave)
        rx = MasterSample()
        m.send_sample(MasterSample(), time.perf_counter())
        assert poll_until(s.poll_sample, rx)
        good = bytearray(rx.to_bytes())
        time.sleep(0.2)  # let the intruder's publisher declaration reach the slave
        wrong_version = bytearray(good)
        wrong_version[2] = 99
        foreign = MasterSample()
        foreign.copy_from(rx)
        foreign.session_id = rx.session_id ^ 1
        foreign.seq = rx.seq + 10
        pub.put(b"\x00" * 17)  # wrong size
        pub.put(bytes(wrong_version))
        pub.put(foreign.to_bytes())
        pub.put(bytes(good))  # a replay of a record already received
        time.sleep(0.2)
        assert not s.poll_sample(rx, time.perf_counter())  # none of them reached the station
        st = s.stats()
        assert (st["malformed"], st["foreign_session"], st["duplicates"]) == (2, 1, 1)
        # the session goes on undisturbed
        marker = MasterSample()
        marker.q_rad[3] = 4.25
        m.send_sample(marker, time.perf_counter())
        assert poll_until(s.poll_sample, rx) and rx.q_rad[3] == 4.25
        assert s.stats()["lost"] == 0
    finally:
        z.close()


@pytest.mark.filterwarnings("ignore::exoframe.link.security.InsecureLinkWarning")
def test_records_of_an_older_master_run_are_refused_after_a_restart():
    port = free_loopback_port()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InsecureLinkWarning)
        s = ZenohSlaveEnd(ZenohLinkConfig(session="r", listen=(f"127.0.0.1:{port}",), security=INSECURE))
        cfg_m = ZenohLinkConfig(session="r", connect=(f"127.0.0.1:{port}",), security=INSECURE)
    rx = MasterSample()
    s.ready()
    try:
        old = ZenohMasterEnd(cfg_m, incarnation=500)
        assert old.wait_for_peer(5)
        old.send_sample(MasterSample(), time.perf_counter())
        assert poll_until(s.poll_sample, rx) and rx.seq >> 32 == 500
        new = ZenohMasterEnd(cfg_m, incarnation=501)  # restarted master (the old one still up: a zombie)
        assert new.wait_for_peer(5)
        sample = MasterSample()
        sample.q_rad[0] = 1.0
        # the new run is adopted through the handshake: its samples echo the slave's reports (issue 16 item 5)
        assert run_handshake(new, s, sample, rx) and rx.q_rad[0] == 1.0 and rx.seq >> 32 == 501
        sample.q_rad[0] = -1.0
        old.send_sample(sample, time.perf_counter())
        time.sleep(0.2)
        assert not s.poll_sample(rx, time.perf_counter()) and rx.q_rad[0] == 1.0
        st = s.stats()
        assert st["old_session"] == 1 and st["peer_restarts"] == 1
        old.close()
        new.close()
    finally:
        s.close()


def test_other_session_name_never_reaches_the_slave(link):
    m, s, port = link
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InsecureLinkWarning)
        other = ZenohMasterEnd(ZenohLinkConfig(session="other", connect=(f"127.0.0.1:{port}",), security=INSECURE))
    try:
        time.sleep(0.3)
        other.send_sample(MasterSample(), time.perf_counter())
        time.sleep(0.1)
        assert not s.poll_sample(MasterSample(), time.perf_counter())
        assert not other.peer_connected()  # nobody subscribes to exoframe/other/m2s
    finally:
        other.close()


def test_stale_samples_are_dropped(link):
    m, s, _ = link
    rx, rep, got = MasterSample(), SlaveReport(), SlaveReport()
    for _ in range(20):  # establish the clock offset at the slave (needs round trips)
        m.send_sample(MasterSample(), time.perf_counter())
        if poll_until(s.poll_sample, rx, 0.5):
            s.send_report(rep, time.perf_counter())
        poll_until(m.poll_report, got, 0.5)
    assert s.stats()["clock_offset_s"] is not None
    m.send_sample(MasterSample(), time.perf_counter() - 1.0)  # stamped one second in the past
    time.sleep(0.1)
    assert not s.poll_sample(rx, time.perf_counter())
    assert s.stats()["stale"] == 1


def test_insecure_mode_warns_and_config_errors_name_the_setting():
    with pytest.warns(InsecureLinkWarning, match="plain TCP"):
        build_zenoh_config(ZenohLinkConfig(session="w", listen=("127.0.0.1:7999",), security=INSECURE))
    with pytest.raises(ValueError, match="endpoint 'localhost'"):
        ZenohLinkConfig(session="w", listen=("localhost",), security=INSECURE)
    with pytest.raises(ValueError, match="session name"):
        ZenohLinkConfig(session="a/b", listen=("127.0.0.1:1",), security=INSECURE)
    with pytest.raises(ValueError, match="listen or connect"):
        ZenohLinkConfig(session="w", security=INSECURE)
    with pytest.raises(ValueError, match="says tls"):
        ZenohLinkConfig(session="w", listen=("tls/127.0.0.1:1",), security=INSECURE)
    with pytest.raises(ValueError, match="security"):
        ZenohLinkConfig(session="w", listen=("127.0.0.1:1",))
    with pytest.raises(ValueError, match="role"):
        open_zenoh_end("observer", ZenohLinkConfig(session="w", listen=("127.0.0.1:1",), security=INSECURE))
    assert issubclass(LinkConfigError, ValueError)


@pytest.mark.filterwarnings("ignore::exoframe.link.security.InsecureLinkWarning")
def test_peer_counts_as_ready_only_once_it_declares_itself_ready():
    port = free_loopback_port()
    s = ZenohSlaveEnd(ZenohLinkConfig(session="rdy", listen=(f"127.0.0.1:{port}",), security=INSECURE))
    m = ZenohMasterEnd(ZenohLinkConfig(session="rdy", connect=(f"127.0.0.1:{port}",), security=INSECURE))
    try:
        assert not m.wait_for_peer(0.5)  # connected, but the slave station is still "loading"
        s.ready()
        assert m.wait_for_peer(5.0) and s.wait_for_peer(5.0)
    finally:
        m.close()
        s.close()


def test_one_forged_higher_incarnation_neither_reaches_nor_locks_out_the_slave(link, raw_zenoh_peer):
    """Issue 16 item 5: on main one sample with incarnation 0xFFFFFFFF locked the real master out for good."""
    m, s, port = link
    z = raw_zenoh_peer(port)
    try:
        pub = z.declare_publisher(m.cfg.key_master_to_slave)
        rx = MasterSample()
        m.send_sample(MasterSample(), time.perf_counter())
        assert poll_until(s.poll_sample, rx)
        time.sleep(0.2)  # let the intruder's publisher declaration reach the slave
        forged = MasterSample()
        forged.copy_from(rx)
        forged.seq = 0xFFFFFFFF << 32 | 1
        forged.q_rad[0] = 9.9
        pub.put(forged.to_bytes())
        time.sleep(0.1)
        assert not s.poll_sample(rx, time.perf_counter())
        for k in range(50):  # the real master goes on and is still obeyed
            real = MasterSample()
            real.q_rad[0] = 0.01 * k
            m.send_sample(real, time.perf_counter())
            assert poll_until(s.poll_sample, rx) and rx.q_rad[0] == pytest.approx(0.01 * k)
        st = s.stats()
        assert st["old_session"] == 0 and st["peer_restarts"] == 0 and st["handshake"] == 1
        assert st["incarnation"] == s.incarnation and not st["peer_locked_out"]
    finally:
        z.close()


@pytest.mark.filterwarnings("ignore::exoframe.link.security.InsecureLinkWarning")
def test_a_replaced_master_that_keeps_sending_records_a_link_fault():
    from exoframe.link.zenoh_link import LINK_PEER_LOCKED_OUT
    from exoframe.safety.faults import FaultLog

    port = free_loopback_port()
    faults = FaultLog("slave")
    s = ZenohSlaveEnd(ZenohLinkConfig(session="lk", listen=(f"127.0.0.1:{port}",), security=INSECURE),
                      faults=faults)
    cfg_m = ZenohLinkConfig(session="lk", connect=(f"127.0.0.1:{port}",), security=INSECURE)
    rx = MasterSample()
    s.ready()
    old = new = None
    try:
        old = ZenohMasterEnd(cfg_m, incarnation=0x11)
        assert old.wait_for_peer(5)
        old.send_sample(MasterSample(), time.perf_counter())
        assert poll_until(s.poll_sample, rx)
        new = ZenohMasterEnd(cfg_m, incarnation=0x22)
        assert new.wait_for_peer(5)
        assert run_handshake(new, s, MasterSample(), rx)
        assert not faults.active
        t_end = time.perf_counter() + 4 * s.health.lockout_after_s
        while time.perf_counter() < t_end:  # the replaced run keeps sending
            old.send_sample(MasterSample(), time.perf_counter())
            time.sleep(0.002)
            s.poll_sample(rx, time.perf_counter())
        assert s.stats()["peer_locked_out"]
        assert faults.active and [f.code for f in faults.faults] == [LINK_PEER_LOCKED_OUT]
    finally:
        for e in (old, new, s):
            if e is not None:
                e.close()
