"""Link security: generated certificates, and real Zenoh sessions on loopback that must keep intruders out."""

import json
import os
import stat
import time

import pytest

zenoh = pytest.importorskip("zenoh")

from cryptography import x509  # noqa: E402
from cryptography.x509.oid import ExtendedKeyUsageOID  # noqa: E402

from exoframe.link.security import SecurityConfig, SecurityError, load_security, make_certs, security_from_table  # noqa: E402
from exoframe.link.zenoh_config import ZenohLinkConfig, free_loopback_port  # noqa: E402
from exoframe.link.zenoh_link import ZenohMasterEnd, ZenohSlaveEnd  # noqa: E402
from exoframe.messages import MasterSample  # noqa: E402


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """The lab's certificates, and a second lab's (a CA the stations do not trust)."""
    d = tmp_path_factory.mktemp("certs")
    make_certs(d / "lab")
    make_certs(d / "other")
    return d


def raw_session(port, proto, extra):
    """A bare Zenoh peer that connects to the slave's port (what an intruder would write)."""
    c = zenoh.Config()
    base = {"mode": "peer", "connect/endpoints": [f"{proto}/127.0.0.1:{port}"], "listen/endpoints": [],
            "scouting/multicast/enabled": False, "scouting/gossip/enabled": False,
            "transport/shared_memory/enabled": False, "transport/unicast/lowlatency": True,
            "transport/unicast/qos/enabled": False, "connect/timeout_ms": 300}
    for k, v in {**base, **extra}.items():
        c.insert_json5(k, json.dumps(v))
    return zenoh.open(c)


def assert_intruder_locked_out(slave, master, z):
    """z can neither inject samples that reach the slave nor read the master's stream; the real pair can."""
    got = []
    # remote origin only: the intruder's own forged puts are delivered to itself locally
    sub = z.declare_subscriber(master.cfg.key_master_to_slave, lambda s: got.append(1),
                               allowed_origin=zenoh.Locality.REMOTE)
    pub = z.declare_publisher(master.cfg.key_master_to_slave)
    forged = MasterSample()
    forged.session_id = master.cfg.session_id
    forged.seq = (master.incarnation + 1) << 32 | 1  # would even look like a newer master run
    forged.q_rad[0] = 9.9
    rx = MasterSample()
    seen_real = False
    for i in range(40):
        pub.put(forged.to_bytes())
        master.send_sample(MasterSample(), time.perf_counter())
        time.sleep(0.01)
        while slave.poll_sample(rx, time.perf_counter()):
            assert rx.q_rad[0] != 9.9, "a forged sample reached the slave"
            seen_real = True
    assert seen_real, "positive control failed: the authenticated master did not reach the slave"
    assert slave.stats()["received"] == slave.stats()["accepted"] > 0  # nothing forged even arrived
    assert got == [], "the intruder read the master's stream"
    sub.undeclare()


def secure_pair(port, sec_slave, sec_master):
    s = ZenohSlaveEnd(ZenohLinkConfig(session="sec", listen=(f"127.0.0.1:{port}",), security=sec_slave))
    m = ZenohMasterEnd(ZenohLinkConfig(session="sec", connect=(f"127.0.0.1:{port}",), security=sec_master))
    s.ready()  # one thread plays both stations: declare both ready before waiting on either
    m.ready()
    assert m.wait_for_peer(5) and s.wait_for_peer(5), "authenticated stations did not connect"
    return m, s


def test_make_certs_issues_a_verifiable_chain_for_both_stations(lab):
    ca = x509.load_pem_x509_certificate((lab / "lab" / "ca.pem").read_bytes())
    other_ca = x509.load_pem_x509_certificate((lab / "other" / "ca.pem").read_bytes())
    for station in ("master", "slave"):
        cert = x509.load_pem_x509_certificate((lab / "lab" / f"{station}.pem").read_bytes())
        cert.verify_directly_issued_by(ca)  # raises if the signature does not check out
        with pytest.raises(Exception):
            cert.verify_directly_issued_by(other_ca)
        san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        assert "localhost" in san.get_values_for_type(x509.DNSName)
        assert any(str(ip) == "127.0.0.1" for ip in san.get_values_for_type(x509.IPAddress))
        eku = cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
        assert ExtendedKeyUsageOID.SERVER_AUTH in eku and ExtendedKeyUsageOID.CLIENT_AUTH in eku
        assert stat.S_IMODE(os.stat(lab / "lab" / f"{station}.key").st_mode) == 0o600
        sec = load_security(lab / "lab" / f"{station}.toml")
        assert sec.mode == "mtls" and sec.tls.cert == lab / "lab" / f"{station}.pem"


def test_make_certs_refuses_to_overwrite_and_adds_extra_hosts(tmp_path):
    make_certs(tmp_path, stations=("robot-pc",), hosts=("exo.lab.local", "10.0.0.7"))
    cert = x509.load_pem_x509_certificate((tmp_path / "robot-pc.pem").read_bytes())
    san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert "exo.lab.local" in san.get_values_for_type(x509.DNSName)
    assert any(str(ip) == "10.0.0.7" for ip in san.get_values_for_type(x509.IPAddress))
    before = (tmp_path / "ca.pem").read_bytes()
    with pytest.raises(SecurityError, match="refusing to overwrite"):
        make_certs(tmp_path, stations=("robot-pc",))
    assert (tmp_path / "ca.pem").read_bytes() == before
    with pytest.raises(SecurityError, match="station name"):
        make_certs(tmp_path / "x", stations=("bad name",))


def test_mtls_pair_works_and_keeps_out_uncertified_wrong_ca_and_plain_tcp_peers(lab):
    port = free_loopback_port()
    m, s = secure_pair(port, load_security(lab / "lab" / "slave.toml"), load_security(lab / "lab" / "master.toml"))
    try:
        ca = str(lab / "lab" / "ca.pem")
        other = lab / "other"
        intruders = {
            "tls, trusts the CA, no client certificate": ("tls", {"transport/link/tls/root_ca_certificate": ca}),
            "tls, certificate from another CA": ("tls", {
                "transport/link/tls/root_ca_certificate": ca,
                "transport/link/tls/connect_certificate": str(other / "master.pem"),
                "transport/link/tls/connect_private_key": str(other / "master.key"),
                "transport/link/tls/enable_mtls": True}),
            "plain tcp to the tls port": ("tcp", {}),
        }
        for name, (proto, extra) in intruders.items():
            z = raw_session(port, proto, extra)
            try:
                assert list(z.info.peers_zid()) == [], f"{name}: opened a session with the slave"
                assert_intruder_locked_out(s, m, z)
            finally:
                z.close()
    finally:
        m.close()
        s.close()


def test_usrpwd_pair_works_and_keeps_out_wrong_password(tmp_path):
    (tmp_path / "users.txt").write_text("master:m-secret\nslave:s-secret\n")
    (tmp_path / "slave.pw").write_text("s-secret\n")

    def sec(user, pw):
        return security_from_table({"mode": "usrpwd", "usrpwd": {"user": user, "password": pw,
                                                                "dictionary_file": "users.txt"}}, tmp_path)

    port = free_loopback_port()
    slave_sec = security_from_table({"mode": "usrpwd", "usrpwd": {
        "user": "slave", "password_file": "slave.pw", "dictionary_file": "users.txt"}}, tmp_path)
    m, s = secure_pair(port, slave_sec, sec("master", "m-secret"))
    try:
        for extra in ({"transport/auth/usrpwd/user": "master", "transport/auth/usrpwd/password": "guess"},
                      {}):  # wrong password; no credentials at all
            z = raw_session(port, "tcp", extra)
            try:
                assert list(z.info.peers_zid()) == []
                assert_intruder_locked_out(s, m, z)
            finally:
                z.close()
    finally:
        m.close()
        s.close()


def test_security_config_errors_name_what_is_missing(tmp_path):
    with pytest.raises(SecurityError, match="needs a \\[tls\\] section"):
        security_from_table({"mode": "mtls"})
    with pytest.raises(SecurityError, match="exactly one of usrpwd.password"):
        security_from_table({"mode": "usrpwd", "usrpwd": {"user": "a", "dictionary_file": "d"}})
    with pytest.raises(SecurityError, match="mode"):
        security_from_table({"mode": "open"})
    with pytest.raises(SecurityError, match="tls.ca_cert"):
        SecurityConfig(mode="mtls", tls={"ca_cert": tmp_path / "nope.pem", "cert": tmp_path / "c",
                                         "key": tmp_path / "k"}).zenoh_settings()
    (tmp_path / "bad.toml").write_text("mode = [")
    with pytest.raises(SecurityError, match="not valid TOML"):
        load_security(tmp_path / "bad.toml")


# ---- issue 16 item 10: make-certs never leaks a key and never leaves a mismatched set -------------------------


def _all_keys(d):
    return sorted(p for p in d.iterdir() if p.suffix == ".key")


def test_make_certs_key_never_lands_in_a_planted_tmp_file_or_through_a_symlink(tmp_path):
    d = tmp_path / "lab"
    d.mkdir()
    outside = tmp_path / "attacker.txt"
    outside.write_text("")
    planted = d / "ca.key.tmp"  # the old predictable temp name, pre-created world-readable by an attacker
    planted.write_text("")
    os.chmod(planted, 0o644)
    for s in ("master", "slave"):
        os.symlink(outside, d / f"{s}.key.tmp")
    make_certs(d)
    assert outside.read_text() == "", "a private key was written through a planted symlink"
    assert planted.read_text() == "", "a private key was written into a planted tmp file"
    keys = _all_keys(d)
    assert [k.name for k in keys] == ["ca.key", "master.key", "slave.key"]
    for k in keys:
        assert not k.is_symlink()
        assert stat.S_IMODE(os.lstat(k).st_mode) == 0o600, f"{k.name} is not 0600"
        assert b"PRIVATE KEY" in k.read_bytes()
    # no temp files of ours are left behind (the attacker's planted ones are not ours to remove)
    ours = sorted(p.name for p in d.iterdir() if p.name.startswith("."))
    assert ours == []


def test_failed_forced_make_certs_leaves_the_old_lab_intact(tmp_path, monkeypatch):
    import exoframe.link.security as security

    make_certs(tmp_path)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    calls = {"n": 0}
    real = security._sign_station_cert if hasattr(security, "_sign_station_cert") else None
    assert real is not None, "make_certs has no per-station step to fail in"

    def boom(*a, **k):
        calls["n"] += 1
        if calls["n"] == 2:  # the CA and the first station are done; the second station fails
            raise OSError("disk full (simulated)")
        return real(*a, **k)

    monkeypatch.setattr(security, "_sign_station_cert", boom)
    with pytest.raises(OSError, match="simulated"):
        make_certs(tmp_path, overwrite=True)
    after = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert after == before, "a failed --force changed or added files"
    # the old set still verifies as one chain
    ca = x509.load_pem_x509_certificate(after["ca.pem"])
    for s in ("master", "slave"):
        x509.load_pem_x509_certificate(after[f"{s}.pem"]).verify_directly_issued_by(ca)


def test_failed_write_mid_install_leaves_the_old_lab_intact(tmp_path, monkeypatch):
    make_certs(tmp_path)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    real_replace = os.replace
    calls = {"n": 0}

    def flaky_replace(src, dst, *a, **k):
        calls["n"] += 1
        if calls["n"] == 4:  # some files already generated and staged; fail part-way
            raise OSError("I/O error (simulated)")
        return real_replace(src, dst, *a, **k)

    monkeypatch.setattr(os, "replace", flaky_replace)
    with pytest.raises(OSError, match="simulated"):
        make_certs(tmp_path, overwrite=True)
    monkeypatch.setattr(os, "replace", real_replace)
    after = {p.name: p.read_bytes() for p in tmp_path.iterdir() if not p.name.startswith(".")}
    assert after == before, "a failure while installing left a CA and certificates that do not match"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")], "temp files left behind"
    for k in _all_keys(tmp_path):
        assert stat.S_IMODE(os.lstat(k).st_mode) == 0o600


def test_generated_station_toml_names_the_real_cli_flag(tmp_path):
    make_certs(tmp_path)
    text = (tmp_path / "slave.toml").read_text()
    assert "--link-config" in text and "--link-security" not in text


# ---- issue 16 item 5: each certificate is bound to one role by Zenoh access control ------------------------------


def test_slave_certificate_cannot_publish_master_samples_to_the_slave(lab):
    """Two real sessions on loopback: the slave station (its generated slave.toml) admits only the master's
    certificate on the master stream; a session holding the slave's own (valid, lab-CA) certificate is refused."""
    d = lab / "lab"
    assert 'peer_common_name = "exoframe master"' in (d / "slave.toml").read_text()
    port = free_loopback_port()
    m, s = secure_pair(port, load_security(d / "slave.toml"), load_security(d / "master.toml"))
    try:
        tls = {"transport/link/tls/root_ca_certificate": str(d / "ca.pem"),
               "transport/link/tls/connect_certificate": str(d / "slave.pem"),
               "transport/link/tls/connect_private_key": str(d / "slave.key"),
               "transport/link/tls/enable_mtls": True}
        z = raw_session(port, "tls", tls)
        try:
            assert list(z.info.peers_zid()), "positive control: the slave's certificate does open a TLS session"
            assert_intruder_locked_out(s, m, z)  # ...but neither its samples nor its subscription get through
        finally:
            z.close()
    finally:
        m.close()
        s.close()


def test_peer_binding_needs_both_fields_and_custom_station_names_get_none(tmp_path):
    with pytest.raises(SecurityError, match="peer_common_name and tls.peer_role"):
        security_from_table({"mode": "mtls", "tls": {"ca_cert": "a", "cert": "b", "key": "c",
                                                      "peer_common_name": "exoframe master"}})
    make_certs(tmp_path, stations=("exo-pc", "robot-pc"))
    assert load_security(tmp_path / "robot-pc.toml").tls.peer_common_name is None
