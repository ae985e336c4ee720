"""CPU placement (exoframe.runtime.placement): the loop thread on its CPU and every child process off it, read
back from /proc while the loop runs; ``--realtime require`` with a placement the machine cannot give ends
before the first tick with exit code 2; the collector is frozen and the loop's allocation stays bounded."""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path

import pytest

from exoframe.runtime.placement import CpuPlacement, cpus_allowed_list, format_cpu_list, parse_cpu_list, thread_ids

DEMO = Path(__file__).resolve().parents[2] / "profiles" / "demo.toml"
CPUS = sorted(os.sched_getaffinity(0))
needs_two = pytest.mark.skipif(len(CPUS) < 2, reason="placement needs two CPUs")


def _children(pid: int) -> list[int]:
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = Path(f"/proc/{d}/stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d))
    return out


def _session(tmp_path, **over):
    from exoframe.profile import load_profile
    from exoframe.runtime import RunOptions, build_session

    pytest.importorskip("exoframe_pybullet")
    opts = RunOptions(duration_s=0.4, rate_hz=250.0, clock="sim", out_dir=str(tmp_path / "run"), **over)
    return build_session(load_profile(DEMO), opts)


@needs_two
def test_loop_thread_on_its_cpu_and_every_child_process_off_it(tmp_path):
    from exoframe_aimech.config import AimechConfig
    from exoframe_aimech.sim_process import SimulatorProcess

    loop_cpu = CPUS[-1]
    before = cpus_allowed_list(os.getpid(), threading.get_native_id())
    # children an earlier test left behind (a writer still finishing its files) are not this session's
    earlier = set(_children(os.getpid()))
    s = _session(tmp_path, loop_cpu=loop_cpu)
    cfg = AimechConfig.model_validate({"simulate": True, "simulator": {"operator": "none"}, "buses": [
        {"name": "rs", "interface": "virtual", "channel": "rs-place"},
        {"name": "dm", "interface": "virtual", "channel": "dm-place"}]})
    seen = {}

    def probe(_s, i, _t):
        if i == 20:  # mid-run: the loop thread and each child as they are while it runs
            seen["loop"] = cpus_allowed_list(os.getpid(), threading.get_native_id())
            seen["children"] = {pid: [cpus_allowed_list(pid, tid) for tid in thread_ids(pid)]
                                for pid in _children(os.getpid()) if pid not in earlier}
            seen["others"] = [cpus_allowed_list(os.getpid(), tid) for tid in thread_ids("self")
                              if tid != threading.get_native_id()]

    with SimulatorProcess(cfg, 0.004) as sim:  # spawned while the placement is in force, as the master does
        s.run(before_tick=probe)
        sim_pid = sim._proc.pid
    assert seen["loop"] == (loop_cpu,)
    kids = seen["children"]
    assert s.trace.writer.pid in kids and sim_pid in kids, kids
    for pid, tasks in kids.items():
        assert tasks, pid
        for aff in tasks:
            assert loop_cpu not in aff and aff, (pid, aff)
    assert all(loop_cpu not in aff for aff in seen["others"])  # the e-stop thread, numpy's, pytest's
    summary = s.summary()
    assert summary["placement"]["loop_cpu"] == loop_cpu
    assert summary["placement"]["side_cpus"] == [c for c in CPUS if c != loop_cpu]
    assert summary["placement"]["gc_frozen"] is True and summary["placement"]["mlock"] is False  # sim clock
    s.trace.close()
    from mcap.reader import make_reader

    with open(tmp_path / "run" / "run.mcap", "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    sess = json.loads(meta["exoframe.session"]["session"])  # the MCAP's /session record, as asked
    assert sess["placement"]["loop_cpu"] == loop_cpu and loop_cpu not in sess["placement"]["side_cpus"]
    # every thread of this process has its CPUs back after the run
    assert cpus_allowed_list(os.getpid(), threading.get_native_id()) == before


@needs_two
def test_require_with_an_impossible_cpu_exits_2_before_the_first_tick(tmp_path, capsys):
    from exoframe.cli.main import main

    out = tmp_path / "run"
    rc = main(["run", "--profile", str(DEMO), "--duration", "0.2", "--loop-cpu", str(max(CPUS) + 64),
               "--realtime", "require", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert err[-1].startswith("error: --realtime require: CPU placement impossible: loop CPU")
    assert not (out / "trace.csv").exists() and not (out / "summary.json").exists()  # no tick ran
    assert cpus_allowed_list(os.getpid(), threading.get_native_id()) == tuple(CPUS)


@needs_two
def test_auto_with_an_impossible_cpu_runs_unplaced_and_says_why(tmp_path):
    s = _session(tmp_path, loop_cpu=max(CPUS) + 64, record=False)
    s.run()
    pl = s.summary()["placement"]
    assert pl["loop_cpu"] is None and "not one this process may use" in pl["why"]


def test_gc_frozen_and_the_loops_allocation_bounded(tmp_path):
    """Disabling the collector for the loop is safe only if the loop does not keep allocating containers: the
    count the loop left does not grow with the run's length (100 ticks against 600)."""
    counts = []
    for d in (0.4, 2.4):
        from exoframe.profile import load_profile
        from exoframe.runtime import RunOptions, build_session

        pytest.importorskip("exoframe_pybullet")
        s = build_session(load_profile(DEMO), RunOptions(duration_s=d, rate_hz=250.0, out_dir=str(tmp_path / f"{d}")))
        s.run()
        pl = s.summary()["placement"]
        assert pl["gc_frozen"] is True
        counts.append(pl["gc_objects_during_loop"])
    # one container per tick would leave 500 more; other threads' one-off allocations while the loop runs (the
    # recording writer's start-up thread) move the count by tens (16 and 47 seen for 50 and 300 ticks)
    assert counts[1] <= counts[0] + 100, counts


def test_cpu_lists_and_the_profile_table():
    from exoframe.profile import ProfileError, profile_from_dict

    assert parse_cpu_list("0,2-3") == (0, 2, 3) and format_cpu_list((0, 2, 3)) == "0,2-3"
    for bad in ("a", "3-1", "-1", "1,,2"):
        with pytest.raises(ValueError):
            parse_cpu_list(bad)
    p = profile_from_dict({"name": "x", "arm": {"upper_arm_mm": 339.0, "forearm_mm": 256.0},
                           "realtime": {"loop_cpu": 1, "side_cpus": [0], "mlock": False}})
    assert p.realtime.loop_cpu == 1 and p.realtime.side_cpus == [0] and p.realtime.mode == "auto"
    with pytest.raises(ProfileError, match="include loop_cpu"):
        profile_from_dict({"name": "x", "arm": {"upper_arm_mm": 339.0, "forearm_mm": 256.0},
                           "realtime": {"loop_cpu": 1, "side_cpus": [1]}})
    with pytest.raises(ValueError, match="needs --loop-cpu"):
        CpuPlacement(None, (0,))


def test_flags_over_the_profile_realtime_table_and_the_report_line(tmp_path):
    from exoframe.cli.main import build_parser
    from exoframe.cli.realtime_args import realtime_options
    from exoframe.profile import load_profile
    from exoframe.runtime.report import placement_line

    prof = tmp_path / "p.toml"
    prof.write_text(DEMO.read_text() + "\n[realtime]\nloop_cpu = 1\nmode = \"off\"\nmlock = false\n")
    profile = load_profile(prof)
    parse = build_parser().parse_args
    got = realtime_options(parse(["run", "--profile", str(prof)]), profile)
    assert (got["loop_cpu"], got["side_cpus"], got["realtime"], got["mlock"]) == (1, None, "off", False)
    got = realtime_options(parse(["run", "--profile", str(prof), "--loop-cpu", "0", "--side-cpus", "1-2",
                                  "--realtime", "require"]), profile)
    assert (got["loop_cpu"], got["side_cpus"], got["realtime"]) == (0, (1, 2), "require")
    line = placement_line({"placement": {"loop_cpu": 1, "side_cpus": [0], "mlock": True, "gc_frozen": True}})
    assert line == ("- placement: loop on CPU 1, side processes on [0]; memory locked: yes; collector frozen "
                    "during the loop: yes")


def test_a_refused_mlockall_is_a_clear_warning_and_the_run_goes_on(monkeypatch, capsys):
    import ctypes
    import errno

    from exoframe.runtime import placement

    class RefusingLibc:
        def mlockall(self, flags):
            ctypes.set_errno(errno.ENOMEM)  # what a memlock limit below the process's size gives
            return -1

        def munlockall(self):
            return 0

    monkeypatch.setattr(placement, "_libc", RefusingLibc)
    for mode in ("auto", "require"):  # a warning under every mode: not a reason to leave a motor off
        p = CpuPlacement(mode=mode)
        info = p.enter_loop(paced=True)
        p.exit()
        assert info["mlock"] is False and "memlock" in info["mlock_why"]
        err = capsys.readouterr().err
        assert err.startswith("warning: memory not locked: mlockall refused (Cannot allocate memory)"), err
    p = CpuPlacement()
    assert p.enter_loop(paced=False)["mlock"] is False and "mlock_why" not in p.info  # sim clock: not tried
    p.exit()
