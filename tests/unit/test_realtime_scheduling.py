"""The paced loop's thread on SCHED_FIFO (exoframe.runtime.realtime): taken for the run, given back after, never
inherited by what the loop starts, refused clearly, and never for a sim-clock run."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from exoframe.exceptions import ConfigError
from exoframe.profile import load_profile
from exoframe.runtime import RunOptions, build_session
from exoframe.runtime.realtime import DEFAULT_PRIORITY, DUTY_MAX, RealtimeScheduling, check_mode

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(not hasattr(os, "SCHED_FIFO"), reason="Linux scheduling policies")


def _may_fifo() -> bool:
    try:
        old = (os.sched_getscheduler(0), os.sched_getparam(0))
        os.sched_setscheduler(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(1))
    except PermissionError:
        return False
    os.sched_setscheduler(0, *old)
    return True


def _policy() -> int:
    return os.sched_getscheduler(0) & ~os.SCHED_RESET_ON_FORK


def _run(clock: str, mode: str = "auto", ticks: int = 40):
    prof = load_profile(ROOT / "profiles" / "demo.toml")
    s = build_session(prof, RunOptions(duration_s=ticks / 500.0, rate_hz=500.0, clock=clock, record=False,
                                       realtime=mode))
    seen = []
    child = []
    caps = set()

    def after_tick(i: int, t: float) -> None:
        seen.append((_policy(), os.sched_getparam(0).sched_priority))
        caps.add(getattr(s.clock, "duty_max", None))
        if i == 5:  # a process the loop's thread starts mid-run
            r = subprocess.run([sys.executable, "-c", "import os; print(os.sched_getscheduler(0))"],
                               capture_output=True, text=True, check=True)
            child.append(int(r.stdout))

    s.run(after_tick=after_tick)
    s.duty_caps_seen = caps
    return s, seen, child


@pytest.mark.skipif(not _may_fifo(), reason="this process may not use SCHED_FIFO (the refusal is tested below)")
def test_a_paced_run_holds_fifo_and_gives_it_back():
    before = (_policy(), os.sched_getparam(0).sched_priority)
    s, seen, child = _run("real")
    assert {p for p, _ in seen} == {os.SCHED_FIFO}
    assert {q for _, q in seen} == {DEFAULT_PRIORITY}
    assert child == [os.SCHED_OTHER]  # SCHED_RESET_ON_FORK: nothing the loop starts runs at its priority
    assert (_policy(), os.sched_getparam(0).sched_priority) == before
    assert s.summary()["scheduling"] == {"policy": "SCHED_FIFO", "priority": DEFAULT_PRIORITY, "mode": "auto",
                                         "why": "", "duty_max": DUTY_MAX}
    # on SCHED_FIFO the clock spins at most to DUTY_MAX of each period (clear of the kernel's RT throttling),
    # and the cap goes with the policy
    assert s.duty_caps_seen == {DUTY_MAX} and s.clock.duty_max is None


def test_a_sim_clock_run_and_off_leave_the_thread_alone():
    before = _policy()
    s, seen, _ = _run("sim")
    assert {p for p, _ in seen} == {before}
    assert s.summary()["scheduling"]["why"] == "not paced (sim clock)"
    s, seen, _ = _run("real", mode="off", ticks=10)
    assert {p for p, _ in seen} == {before}
    assert s.summary()["scheduling"]["policy"] == "normal"
    assert s.duty_caps_seen == {None}  # a normal thread is never throttled: its spin is as asked


def test_refused_where_not_permitted_auto_says_why_and_require_does_not_start(tmp_path):
    # an unprivileged user with no rtprio limit (nobody, when these tests run as root; else this user)
    code = textwrap.dedent("""
        import json, os, resource
        from exoframe.exceptions import StartupError
        from exoframe.runtime.realtime import RealtimeScheduling
        resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
        if os.geteuid() == 0:
            os.setgroups([]); os.setresgid(65534, 65534, 65534); os.setresuid(65534, 65534, 65534)
        info = RealtimeScheduling("auto").enter()
        try:
            RealtimeScheduling("require").enter()
            req = "started"
        except StartupError as e:
            req = str(e)
        print(json.dumps({"info": info, "require": req, "policy": os.sched_getscheduler(0)}))
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=60)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["info"]["policy"] == "normal" and "not permitted" in out["info"]["why"]
    assert "CAP_SYS_NICE" in out["require"] and out["require"].startswith("--realtime require")
    assert out["policy"] == os.SCHED_OTHER


@pytest.mark.parametrize("mode, prio, words", [("fast", 80, "auto, require, off"), ("auto", 0, "1 to 99"),
                                                ("auto", 100, "1 to 99"), ("auto", 50.5, "integers")])
def test_bad_modes_and_priorities_are_refused_by_name(mode, prio, words):
    with pytest.raises(ConfigError, match=words):
        check_mode(mode, prio)
    with pytest.raises(ConfigError, match=words):
        RealtimeScheduling(mode, prio)


def test_the_cli_refuses_a_bad_priority_before_building_anything(tmp_path, capsys):
    from exoframe.cli.main import main

    rc = main(["run", "--duration", "0.1", "--clock", "real", "--realtime-priority", "0",
               "--out", str(tmp_path / "run")])
    assert rc != 0
    assert "1 to 99" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_a_refused_require_ends_the_run_before_its_first_tick(tmp_path):
    # the session is built first (the plugins' files are read as this user), then the process gives up the right
    code = textwrap.dedent(f"""
        import os, resource
        from exoframe.exceptions import StartupError
        from exoframe.profile import load_profile
        from exoframe.runtime import RunOptions, build_session
        s = build_session(load_profile({str(ROOT / "profiles" / "demo.toml")!r}),
                          RunOptions(duration_s=0.1, rate_hz=500.0, clock="real", record=False, realtime="require"))
        resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
        if os.geteuid() == 0:
            os.setgroups([]); os.setresgid(65534, 65534, 65534); os.setresuid(65534, 65534, 65534)
        try:
            s.run()
            print("ran", s.ticks_done)
        except StartupError as e:
            print("refused", s.ticks_done, s.master.engaged, str(e))
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert r.returncode == 0, r.stderr
    words = r.stdout.split()
    assert words[:3] == ["refused", "0", "False"], r.stdout
    assert "not permitted" in r.stdout


@pytest.mark.skipif(not _may_fifo() or len(os.sched_getaffinity(0)) < 2, reason="needs SCHED_FIFO and 2 CPUs")
def test_auto_leaves_a_one_cpu_thread_normal_and_require_takes_it():
    old = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(old)})
    try:
        auto = RealtimeScheduling("auto")
        info = auto.enter()
        assert info["policy"] == "normal" and "one usable CPU" in info["why"] and _policy() == os.SCHED_OTHER
        auto.exit()
        req = RealtimeScheduling("require")
        assert req.enter()["policy"] == "SCHED_FIFO" and _policy() == os.SCHED_FIFO
        req.exit()
        assert _policy() == os.SCHED_OTHER
    finally:
        os.sched_setaffinity(0, old)
