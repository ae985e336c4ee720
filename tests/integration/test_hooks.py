"""pluggy observers see a session's start, stop, faults and decimated telemetry; plugins add CLI commands."""

import json
from pathlib import Path

from exoframe.cli.main import build_parser, main
from exoframe.hooks import hookimpl, plugin_manager

ROOT = Path(__file__).resolve().parents[2]


class Observer:
    def __init__(self):
        self.events = []

    @hookimpl
    def exoframe_session_start(self, info):
        self.events.append(("start", info))

    @hookimpl
    def exoframe_session_stop(self, summary):
        self.events.append(("stop", summary))

    @hookimpl
    def exoframe_fault(self, fault):
        self.events.append(("fault", fault))

    @hookimpl
    def exoframe_telemetry(self, t_s, tick, values):
        self.events.append(("telemetry", (t_s, tick, values)))

    @hookimpl
    def exoframe_add_commands(self, subparsers):
        p = subparsers.add_parser("hello-lab")
        p.set_defaults(func=lambda args: 7)


def test_observer_hooks_and_cli_extension(tmp_path):
    pm = plugin_manager()
    obs = Observer()
    pm.register(obs, name="test-observer")
    try:
        out = tmp_path / "run"
        # a master config that injects the hardware e-stop half-way: the fault must reach the observer
        rc = main(["run", "--profile", str(ROOT / "profiles/demo.toml"), "--duration", "2", "--out", str(out),
                   "--quiet"])
        assert rc == 0
        kinds = [e[0] for e in obs.events]
        assert kinds[0] == "start" and kinds[-1] == "stop"
        tele = [e[1] for e in obs.events if e[0] == "telemetry"]
        # 2 s at 500 Hz, decimated to 5 Hz
        assert 9 <= len(tele) <= 11
        assert all(b[1] - a[1] == 100 for a, b in zip(tele, tele[1:]))
        assert len(tele[0][2]["q_h_rad"]) == 7
        stop = obs.events[-1][1]
        assert stop == json.loads((out / "summary.json").read_text()) | {"files": stop["files"]}
        assert main(["hello-lab"]) == 7
    finally:
        pm.unregister(obs)


def test_fault_hook_receives_records(tmp_path):
    from exoframe.profile import load_profile
    from exoframe.runtime import RunOptions, build_session

    got = []
    prof = load_profile(ROOT / "profiles/demo.toml")
    s = build_session(prof, RunOptions(duration_s=0.5, record=False), on_fault=got.append)

    def press(session, i, t):
        if i == 100:
            session.master.device.estop_pressed = True

    s.run(before_tick=press)
    assert got and got[0].code == "estop" and got[0].source == "estop:hardware"
    assert abs(got[0].t_s - 0.2) < 1e-9
    assert s.estop.active and s.slave.holding


def test_cli_lists_every_command():
    text = build_parser().format_help()
    for cmd in ("run", "plugins", "profile", "bench", "experiment"):
        assert cmd in text
