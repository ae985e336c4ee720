"""``exoframe doctor``: every check gives a verdict on this machine (including the ones that must say n/a here),
and a bad limit, a refused SCHED_FIFO or a bus-off CAN controller shows as a failure with its fix."""

from __future__ import annotations

import json
import os
import platform
import resource
import shutil
from pathlib import Path

import pytest

from exoframe import doctor
from exoframe.doctor import VERDICTS

#: `ip -details -json link show` of a machine with one CAN controller bus-off, one up, and a vcan
#: (iproute2's own keys: linkinfo.info_kind, info_data.state, info_data.bittiming.bitrate)
IP_JSON = json.dumps([
    {"ifname": "lo", "flags": ["LOOPBACK", "UP"], "link_type": "loopback"},
    {"ifname": "can0", "flags": ["NOARP", "UP", "LOWER_UP", "ECHO"], "link_type": "can",
     "linkinfo": {"info_kind": "can", "info_data": {"state": "ERROR-ACTIVE", "bittiming": {"bitrate": 1000000}}}},
    {"ifname": "can1", "flags": ["NOARP", "UP", "ECHO"], "link_type": "can",
     "linkinfo": {"info_kind": "can", "info_data": {"state": "BUS-OFF", "bittiming": {"bitrate": 1000000}}}},
    {"ifname": "vcan0", "flags": ["NOARP", "UP", "LOWER_UP"], "link_type": "can",
     "linkinfo": {"info_kind": "vcan"}}])


def test_doctor_json_has_every_check_with_a_verdict(capsys):
    from exoframe.cli.main import main

    assert main(["doctor", "--json", "--paced-s", "0.2"]) == 0
    checks = json.loads(capsys.readouterr().out)["checks"]
    names = [c["name"] for c in checks]
    assert names == ["kernel preemption", "isolated CPUs", "CPU governor", "RLIMIT_RTPRIO", "memlock limit",
                     "SCHED_FIFO", "CAN interfaces", "zenoh", "view browser", "paced loop"]
    for c in checks:
        assert set(c) == {"name", "verdict", "detail", "fix"} and c["verdict"] in VERDICTS and c["detail"], c
        assert bool(c["fix"]) == (c["verdict"] in ("warn", "fail")), c  # a fix exactly where one is needed
    by = {c["name"]: c for c in checks}
    # what this machine is, read independently
    rt = "PREEMPT_RT" in platform.version() or Path("/sys/kernel/realtime").exists()
    assert by["kernel preemption"]["verdict"] == ("ok" if rt else "warn")
    iso = any(w.startswith(("isolcpus=", "nohz_full=")) for w in Path("/proc/cmdline").read_text().split())
    assert by["isolated CPUs"]["verdict"] == ("ok" if iso else "warn")
    has_freq = any(Path("/sys/devices/system/cpu").glob("cpu[0-9]*/cpufreq/scaling_governor"))
    assert (by["CPU governor"]["verdict"] == "n/a") == (not has_freq)
    has_can = any((Path("/sys/class/net") / d / "type").read_text().strip() == "280"  # ARPHRD_CAN
                  for d in os.listdir("/sys/class/net"))
    assert (by["CAN interfaces"]["verdict"] == "n/a") == (not has_can)
    assert (by["view browser"]["verdict"] == "ok") == any(shutil.which(b) for b in ("chromium", "chromium-browser",
                                                                                   "google-chrome"))
    assert by["zenoh"]["verdict"] == "ok"  # a dependency of exoframe
    assert "periods lost" in by["paced loop"]["detail"] and "0.2 s at 1000 Hz" in by["paced loop"]["detail"]
    root = os.geteuid() == 0
    if root:
        assert by["SCHED_FIFO"]["verdict"] == "ok" and by["RLIMIT_RTPRIO"]["verdict"] == "ok"


def test_the_text_report_prints_each_verdict_and_fix(capsys):
    from exoframe.cli.main import main

    assert main(["doctor", "--paced-s", "0.05"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") >= 10 and "[" in out and "paced loop" in out
    with pytest.raises(SystemExit):
        main(["doctor", "--nope"])
    assert main(["doctor", "--paced-s", "0"]) == 2


def test_injected_bad_limits_fail_with_their_fix(monkeypatch):
    monkeypatch.setattr(doctor, "effective_caps", lambda: 0)  # no CAP_SYS_NICE, no CAP_IPC_LOCK
    limits = {resource.RLIMIT_RTPRIO: (0, 0), resource.RLIMIT_MEMLOCK: (8 << 20, 8 << 20)}
    monkeypatch.setattr(doctor, "getrlimit", lambda which: limits[which])
    rt, mem = doctor.check_rtprio(), doctor.check_memlock()
    assert rt.verdict == "fail" and "rtprio limit 0 < the loop's priority 80" in rt.detail
    assert "rtprio 99" in rt.fix and "limits.conf" in rt.fix
    assert mem.verdict == "fail" and "8 MiB" in mem.detail and "memlock unlimited" in mem.fix
    limits.update({resource.RLIMIT_RTPRIO: (99, 99), resource.RLIMIT_MEMLOCK: (resource.RLIM_INFINITY,) * 2})
    assert doctor.check_rtprio().verdict == "ok" and doctor.check_memlock().verdict == "ok"


def test_a_refused_sched_fifo_fails_with_its_fix(monkeypatch):
    def refuse(*_a):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    c = doctor.check_sched_fifo()
    assert c.verdict == "fail" and "Operation not permitted" in c.detail and "cap_sys_nice" in c.fix


def test_can_interfaces_state_and_bitrate_from_ip():
    cans = doctor.can_interfaces(IP_JSON)
    assert [(c["name"], c["state"], c["bitrate"], c["up"]) for c in cans] == [
        ("can0", "ERROR-ACTIVE", 1000000, True), ("can1", "BUS-OFF", 1000000, True), ("vcan0", None, None, True)]
    c = doctor.check_can(IP_JSON, detected=[])
    assert c.verdict == "fail" and "can1" in c.fix and "bitrate 1000000" in c.detail
    ok = json.dumps(json.loads(IP_JSON)[:2])
    assert doctor.check_can(ok, detected=[]).verdict == "ok"
    assert doctor.check_can("[]", detected=[]).verdict == "n/a"


def test_kernel_governor_and_isolation_from_other_machines(monkeypatch):
    files = {"/proc/cmdline": "quiet isolcpus=3 nohz_full=3", "/sys/kernel/realtime": "1"}
    monkeypatch.setattr(doctor, "read_text", lambda p: files.get(p))
    assert doctor.check_isolation().verdict == "ok" and "isolcpus=3" in doctor.check_isolation().detail
    assert doctor.check_preemption().verdict == "ok"
    assert doctor.check_governor().verdict == "n/a"  # no cpufreq files
    files["/sys/devices/system/cpu/cpu0/cpufreq/scaling_governor"] = "powersave\n"
    gov = doctor.check_governor()
    assert gov.verdict == "warn" and "cpu0 powersave" in gov.detail and "performance" in gov.fix
    files["/proc/cmdline"] = "quiet"
    iso = doctor.check_isolation()
    assert iso.verdict == "warn" and "--loop-cpu" in iso.fix


def test_a_paced_loop_that_loses_periods_fails(monkeypatch):
    def stalled(duration_s, rate_hz, loop_cpu, res):
        res.update(n=1000, lost=50, p99_us=950.0, sched="normal")

    monkeypatch.setattr(doctor, "_paced", stalled)
    c = doctor.check_paced_loop(1.0)
    assert c.verdict == "fail" and "50 of 1000 periods lost (5.00 %)" in c.detail and c.fix
