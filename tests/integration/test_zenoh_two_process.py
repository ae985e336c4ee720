"""Networked teleoperation: a sim-exo master process and a pybullet slave process over Zenoh on 127.0.0.1.

The test process watches the slave's report stream as a third Zenoh peer (plain TCP: these runs use
``--insecure``; the authenticated variants are covered in tests/unit/test_link_security.py), so it knows when
the session is really teleoperating before it injects faults or kills a station.

Watchdog times are raised above the paper's 5 ms for these runs (``[safety.watchdog]`` in the test profile):
on this shared 2-core machine two real-clock stations plus other jobs see scheduling gaps of several ms, and
the tests check the watchdog *behaviour* against whatever time is configured.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

zenoh = pytest.importorskip("zenoh")
pytest.importorskip("pybullet")

from exoframe.link.zenoh_config import free_loopback_port  # noqa: E402
from exoframe.messages import FLAG_HOLDING, VERSION, MasterSample, SlaveReport  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SAMPLE_TIMEOUT_S = 0.05
REPORT_TIMEOUT_S = 0.1
#: stated margin: networked slave tracking RMS may exceed the in-process (sim clock) run's by this much
TRACKING_MARGIN_M = 0.010


@pytest.fixture(scope="module")
def profile(tmp_path_factory):
    text = (REPO / "profiles" / "demo.toml").read_text()
    text = text.replace('name = "demo"', 'name = "netdemo"', 1)
    text += (f"\n[safety.watchdog]\nmaster_sample_timeout_s = {SAMPLE_TIMEOUT_S}\n"
             f"slave_report_timeout_s = {REPORT_TIMEOUT_S}\n")
    p = tmp_path_factory.mktemp("profile") / "netdemo.toml"
    p.write_text(text)
    return p


#: how long after SIGINT in the peer wait the station must have exited, s: a third of the 30 s wait it ends, over
#: 5x the idle figure (test_ctrl_c_while_waiting_for_the_peer_exits_at_once's docstring)
CTRL_C_EXIT_S = 10.0
#: the session length of the station that outlives its killed peer, s (its fault and 0.3 s of holding after it
#: must come before its end, however late the busy test process kills the peer)
SURVIVOR_S = 8.0


def station(role, profile, port, out, duration_s, session):
    ep = ["--listen", f"127.0.0.1:{port}"] if role == "slave" else ["--connect", f"127.0.0.1:{port}"]
    cmd = [sys.executable, "-W", "ignore", "-m", "exoframe.cli.main", "run", "--role", role, "--link", "zenoh",
           *ep, "--insecure", "--session", session, "--profile", str(profile), "--duration", str(duration_s),
           "--clock", "real", "--rate", "500", "--out", str(out), "--quiet", "--peer-timeout", "30"]
    return subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})


def wait_teleoperating(z, session, seconds, timeout_s=60.0):
    """Block until the slave has reported 'not holding' (tracking the master) for ``seconds``."""
    sub = z.declare_subscriber(f"exoframe/{session}/s2m", zenoh.handlers.RingChannel(64))
    rep = SlaveReport()
    t_first = None
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline:
            s = sub.try_recv()  # never a blocking recv: a slave that has exited must fail the test, not hang it
            if s is None:
                time.sleep(0.005)
                continue
            rep.from_bytes(s.payload.to_bytes())
            if rep.flags & FLAG_HOLDING:
                t_first = None
            elif t_first is None:
                t_first = time.monotonic()
            elif time.monotonic() - t_first >= seconds:
                return
    finally:
        sub.undeclare()
    raise AssertionError("the slave never tracked the master for long enough")


def finish(p, timeout_s=60):
    out, _ = p.communicate(timeout=timeout_s)
    return p.returncode, out


def load(d):
    return json.loads((Path(d) / "summary.json").read_text())


def trace(d):
    path = Path(d) / "trace.csv"
    head = path.read_text().splitlines()[0].split(",")
    rows = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {h: rows[:, i] for i, h in enumerate(head)}


def test_networked_run_tracks_like_in_process_and_shrugs_off_malformed_bytes(profile, tmp_path, raw_zenoh_peer):
    from exoframe.cli.main import main

    dur_master = 3.0
    assert main(["run", "--profile", str(profile), "--duration", str(dur_master), "--out", str(tmp_path / "inproc"),
                 "--quiet"]) == 0
    inproc = load(tmp_path / "inproc")

    port = free_loopback_port()
    slave = station("slave", profile, port, tmp_path / "slave", dur_master + 1.5, "net1")
    master = station("master", profile, port, tmp_path / "master", dur_master, "net1")
    z = raw_zenoh_peer(port)  # observes the slave's listener with no exoframe code
    try:
        wait_teleoperating(z, "net1", 0.5)
        # mid-run, garbage on the sample stream: 6 wrong-size, 4 right-size wrong-version, 3 bad magic
        pub = z.declare_publisher("exoframe/net1/m2s")
        good = MasterSample().to_bytes()
        wrong_version = bytearray(good)
        wrong_version[2] = VERSION + 1
        bad_magic = bytearray(good)
        bad_magic[0] ^= 0xFF
        for payload, k in ((b"\x01" * 33, 6), (bytes(wrong_version), 4), (bytes(bad_magic), 3)):
            for _ in range(k):
                pub.put(payload)
                time.sleep(0.002)
        rc_m, out_m = finish(master)
        rc_s, out_s = finish(slave)
    finally:
        z.close()
        for p in (master, slave):
            if p.poll() is None:
                p.kill()
    assert rc_m == 0, out_m
    assert rc_s == 0, out_s
    ms, ss = load(tmp_path / "master"), load(tmp_path / "slave")
    # each station writes its report and its side's plot, like an in-process run (issue 31)
    for side, plot in (("master", "master.png"), ("slave", "tracking.png")):
        report = (tmp_path / side / "report.md").read_text()
        assert f"({side} station)" in report and f"![{plot}]({plot})" in report
        assert (tmp_path / side / plot).stat().st_size > 10_000
    assert "tracking of the scaled master target" in (tmp_path / "slave" / "report.md").read_text()
    ml, sl = ms["link"], ss["link"]
    # the link: nothing lost or reordered on loopback TCP; the garbage dropped and counted, nothing else
    assert sl["malformed"] == 13 and sl["foreign_session"] == 0 and ml["malformed"] == 0
    assert sl["lost"] == 0 and sl["reordered"] == 0 and ml["lost"] == 0 and ml["reordered"] == 0
    assert sl["accepted"] >= 0.9 * ms["ticks"]
    # two independent round-trip offset estimates must agree: theta_master = -theta_slave (to ~tick size)
    assert ml["clock_offset_s"] is not None and sl["clock_offset_s"] is not None
    assert abs(ml["clock_offset_s"] + sl["clock_offset_s"]) < 0.004
    assert 0 < ml["round_trip_us"]["p50"] < 50_000 and ml["latency_one_way_us"]["p99"] < 100_000
    # no faults while both were up: the slave's only fault is its watchdog after the master's clean exit
    assert [f["code"] for f in ms["faults"]] == []
    assert all(f["code"] in ("watchdog_master_samples_stale", "reset") for f in ss["faults"])
    # the operator's view (issue 17): end to end on the slave (master times through the link's clock offset), the
    # haptic round trip on the master (a sample's answer is used at a later master tick: > 0). A master tick
    # counts one round trip when a report answering a newer sample arrived; reports that arrive bunched (several
    # per master tick, as Zenoh delivers them when a loaded host runs its threads late) count once, for the
    # newest, the one whose answer the torque uses. So the count is the ticks with fresh feedback: 1024-1033 of
    # 1500 on an idle host, 405 seen once under the full suite's load; a tenth still fails a histogram
    # that is empty or filled only at start-up
    e2e, rt = ss["end_to_end"], ms["haptic_round_trip_ms"]
    assert e2e["lag_basis"] == "round_trip_offset" and e2e["ticks"] >= 0.9 * ss["engaged_ticks"]
    assert 0.0 <= e2e["lag_ms"] < 200.0 and e2e["tracking_rms_m"] is not None
    assert rt["count"] > 0.1 * ms["ticks"] and 0.0 < rt["p50"] <= rt["p99"] < 100.0
    # tracking within the stated margin of the in-process run over the engaged ticks
    assert ss["engaged_ticks"] >= 0.8 * ms["ticks"]
    assert ss["tracking_rms_m"] <= inproc["tracking_rms_m"] + TRACKING_MARGIN_M, (ss["tracking_rms_m"],
                                                                                  inproc["tracking_rms_m"])


def test_killed_master_leaves_the_slave_holding_within_the_watchdog_time(profile, tmp_path, raw_zenoh_peer):
    port = free_loopback_port()
    # the survivor runs SURVIVOR_S: the kill comes once the test has seen 0.7 s of tracking, about 1 s into an
    # idle run, but 3.2 s in beside a load of 8 (3.5 s then left 24 ticks after the fault, or none)
    slave = station("slave", profile, port, tmp_path / "slave", SURVIVOR_S, "net2")
    master = station("master", profile, port, tmp_path / "master", 30.0, "net2")
    z = raw_zenoh_peer(port)  # observes the slave's listener with no exoframe code
    try:
        wait_teleoperating(z, "net2", 0.7)
        master.send_signal(signal.SIGKILL)  # no goodbye, no e-stop: the process just vanishes
        master.wait(10)
        rc_s, out_s = finish(slave)
    finally:
        z.close()
        for p in (master, slave):
            if p.poll() is None:
                p.kill()
    assert rc_s == 0, out_s
    ss = load(tmp_path / "slave")
    tr = trace(tmp_path / "slave")
    t, eng = tr["t_s"], tr["engaged"]
    stale = [f for f in ss["faults"] if f["code"] == "watchdog_master_samples_stale"]
    assert stale, ss["faults"]
    t_fault = stale[-1]["t_s"]
    t_last_engaged = t[eng > 0.5].max()
    # the slave stopped following at once and raised the fault within the watchdog time (+ tick jitter)
    assert 0 <= t_fault - t_last_engaged <= SAMPLE_TIMEOUT_S + 0.03
    after = t > t_fault + 0.1
    assert after.sum() > 150 and (eng[after] == 0).all() and (tr["fault"][after] == 1).all()
    q_cols = [k for k in tr if k.startswith("q_r_")]
    q_after = np.stack([tr[k][after] for k in q_cols], axis=1)
    assert np.ptp(q_after, axis=0).max() < 2e-3  # held still (rad), not drifting or replaying old samples


def test_killed_slave_leaves_the_master_in_gravity_compensation_without_feedback(profile, tmp_path,
                                                                                   raw_zenoh_peer):
    from exoframe.exo.model import ExoModel
    from exoframe.profile import load_profile
    from exoframe.safety.master_envelope import MasterEnvelope

    port = free_loopback_port()
    slave = station("slave", profile, port, tmp_path / "slave", 30.0, "net3")
    master = station("master", profile, port, tmp_path / "master", SURVIVOR_S, "net3")
    z = raw_zenoh_peer(port)  # observes the slave's listener with no exoframe code
    try:
        wait_teleoperating(z, "net3", 0.7)
        slave.send_signal(signal.SIGKILL)
        slave.wait(10)
        rc_m, out_m = finish(master)
    finally:
        z.close()
        for p in (master, slave):
            if p.poll() is None:
                p.kill()
    assert rc_m == 0, out_m
    ms = load(tmp_path / "master")
    tr = trace(tmp_path / "master")
    t, fb = tr["t_s"], tr["feedback_ok"]
    stale = [f for f in ms["faults"] if f["code"] == "watchdog_slave_reports_stale"]
    assert stale, ms["faults"]
    t_fault = stale[-1]["t_s"]
    t_last_fb = t[fb > 0.5].max()
    assert 0 <= t_fault - t_last_fb <= REPORT_TIMEOUT_S + 0.03
    after = np.flatnonzero(t > t_fault + 0.05)
    assert after.size > 150 and (fb[after] == 0).all()
    assert np.abs(np.stack([tr["f_ref_x"], tr["f_ref_y"], tr["f_ref_z"]])[:, after]).max() == 0.0
    # the torque is the safe state: gravity of the operator's exo at the measured q, minus safe damping;
    # recomputed here from the trace (dq by finite differences of q)
    prof = load_profile(str(profile))
    exo = ExoModel(prof.arm.upper_arm_mm, prof.arm.forearm_mm)
    env = MasterEnvelope(prof, 0.002)
    jn = [k[len("q_h_"):] for k in tr if k.startswith("q_h_")]
    q = np.stack([tr[f"q_h_{j}"] for j in jn], axis=1)
    tau = np.stack([tr[f"tau_h_{j}"] for j in jn], axis=1)
    errs = []
    for i in after[1:-1:25]:
        dq = (q[i + 1] - q[i - 1]) / (t[i + 1] - t[i - 1])
        exo.update(q[i])
        expect = np.clip(exo.gravity_nm - env.kd_safe_nm_s_per_rad * dq, -env.tau_max_nm, env.tau_max_nm)
        errs.append(np.abs(tau[i] - expect).max())
    assert np.median(errs) < 0.3, errs  # N m; finite-difference dq on a jittery real clock is the slack
    assert np.abs(exo.gravity_nm).max() > 1.0  # gravity is not trivially zero in this pose


def test_restarted_master_is_accepted_and_the_slave_re_latches_without_a_jump(profile, tmp_path, raw_zenoh_peer):
    port = free_loopback_port()
    # the slave outlives both masters' start-up (imports, pybullet: 2-3 s each idle, over 10 s each at load 12,
    # where a 15 s slave ended before the second master tracked); it is stopped by SIGINT once that is seen
    slave = station("slave", profile, port, tmp_path / "slave", 120.0, "net4")
    first = station("master", profile, port, tmp_path / "m1", 30.0, "net4")
    z = raw_zenoh_peer(port)  # observes the slave's listener with no exoframe code
    second = None
    try:
        wait_teleoperating(z, "net4", 0.5)
        first.send_signal(signal.SIGKILL)
        first.wait(10)
        second = station("master", profile, port, tmp_path / "m2", 1.5, "net4")  # a new run of the master
        wait_teleoperating(z, "net4", 0.5)
        rc_2, out_2 = finish(second)
        slave.send_signal(signal.SIGINT)  # the restart is over: a clean early stop (files written, rc 130)
        rc_s, out_s = finish(slave)
    finally:
        z.close()
        for p in (first, second, slave):
            if p is not None and p.poll() is None:
                p.kill()
    assert rc_2 == 0 and rc_s == 130, (out_2, out_s)
    assert load(tmp_path / "slave")["stopped_early"] == "sigint"
    sl = load(tmp_path / "slave")["link"]
    assert sl["peer_restarts"] == 1 and sl["lost"] == 0 and sl["old_session"] == 0
    tr = trace(tmp_path / "slave")
    t, eng = tr["t_s"], tr["engaged"]
    on = eng > 0.5
    rises = np.flatnonzero(on[1:] & ~on[:-1]) + 1  # ticks where the slave (re-)latched
    assert len(rises) >= 1 and t[rises[-1]] > t[np.flatnonzero(on)[0]] + 0.3, "never re-engaged after the restart"
    q = np.stack([tr[k] for k in tr if k.startswith("q_r_")], axis=1)
    dt = np.diff(t)[:, None]
    # no jump anywhere, in particular at the re-latch: joint speed stays within the 120 deg/s slave limit
    assert (np.abs(np.diff(q, axis=0)) / dt).max() <= np.radians(120.0) * 1.05
    r = rises[-1]
    target = np.stack([tr["target_x"], tr["target_y"], tr["target_z"]], axis=1)
    ee = np.stack([tr["ee_r_x"], tr["ee_r_y"], tr["ee_r_z"]], axis=1)
    assert np.linalg.norm(target[r] - ee[r]) < 0.01  # the new reference starts where the robot is (m)


def test_ctrl_c_while_waiting_for_the_peer_exits_at_once(profile, tmp_path, raw_zenoh_peer):
    """Issue 16 item 6: SIGINT during the (30 s) peer wait ends the station well before the wait would have, with
    its summary. The bound is CTRL_C_EXIT_S: measured with the host at load 9-13 (seven sessions on 2 cores),
    8.2 s before issue 32's fixes (1.4 s of real-time set-up for a loop that runs no tick, 4.9 s of a trace
    writer at nice 19 waiting for a CPU to read its end frame), 3.4 s after; idle about 0.7 s."""
    port = free_loopback_port()
    out = tmp_path / "slave"
    p = station("slave", profile, port, out, 5.0, "ctrlc")
    z = None
    try:
        deadline = time.monotonic() + 60.0
        while z is None and time.monotonic() < deadline:  # the slave listens once its link end is open
            try:
                z = raw_zenoh_peer(port)
                if not list(z.info.peers_zid()):
                    z.close()
                    z = None
            except Exception:
                z = None
            if z is None:
                assert p.poll() is None, p.communicate()[0]
                time.sleep(0.1)
        assert z is not None, "the slave never listened"
        # the slave is waiting for its peer once it subscribes to the master's key (ready()); we never
        # subscribe to its reports, so it keeps waiting (for the 30 s --peer-timeout, on main)
        pub = z.declare_publisher("exoframe/ctrlc/m2s")
        while not pub.matching_status.matching:
            assert time.monotonic() < deadline and p.poll() is None, "the slave never got to its peer wait"
            time.sleep(0.02)
        time.sleep(0.2)
        t0 = time.monotonic()
        p.send_signal(signal.SIGINT)
        try:
            p.wait(timeout=CTRL_C_EXIT_S)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"Ctrl-C during the peer wait was ignored for more than {CTRL_C_EXIT_S} s") from None
        assert time.monotonic() - t0 < CTRL_C_EXIT_S
        text = p.communicate()[0]
        assert p.returncode == 130, text
        s = load(out)
        assert s["peer_found"] is False and s["stopped_early"] == "sigint"
        assert "no peer subscribed" not in text
    finally:
        if z is not None:
            z.close()
        if p.poll() is None:
            p.kill()
            p.communicate()
