"""SIGINT / SIGTERM at every start-up step of ``exoframe run`` (exoframe.runtime.signals): the run ends before its
first engaged tick with exit code 130, and every AIMech motor that was enabled has been sent its disable; a second
signal during the shutdown still leaves a complete summary.json and report.md."""

import json

import pytest

pytest.importorskip("pybullet")
pytest.importorskip("exoframe_aimech")

from exoframe.cli.main import main  # noqa: E402
from exoframe.experiments.faults import _aimech_config  # noqa: E402
from exoframe.runtime.signals import SIGNAL_AT_ENV, STARTUP_STEPS  # noqa: E402


@pytest.fixture
def motors_at_close(monkeypatch):
    """Every AIMech simulator closed in the test: per motor (name, enables, disables, still enabled)."""
    from exoframe_aimech.motor_sim import MotorSimulator

    seen = []
    orig = MotorSimulator.close

    def close(self):
        orig(self)
        seen.append([(m.name if hasattr(m, "name") else m.index, m.enable_commands, m.disable_commands, m.enabled)
                     for m in self.motors if m.index >= 0])

    monkeypatch.setattr(MotorSimulator, "close", close)
    return seen


def _run(tmp_path, monkeypatch, step, sig="SIGINT", aimech=True):
    monkeypatch.setenv(SIGNAL_AT_ENV, f"{step}:{sig}")
    out = tmp_path / step.replace(":", "_")
    argv = ["run", "--profile", "profiles/demo.toml", "--duration", "0.2", "--quiet", "--out", str(out)]
    if aimech:
        argv += ["--master", "aimech", "--master-config", json.dumps(_aimech_config())]
    return main(argv), out


@pytest.mark.parametrize("step", STARTUP_STEPS)
def test_signal_at_each_startup_step_ends_before_the_first_tick(tmp_path, monkeypatch, motors_at_close, step):
    sig = "SIGTERM" if step in ("build:mapping", "loop:started") else "SIGINT"
    rc, out = _run(tmp_path, monkeypatch, step, sig)
    assert rc == 130
    summary = out / "summary.json"
    if summary.exists():  # the session was built: it stopped before its first tick, e-stopped by the signal
        doc = json.loads(summary.read_text())
        assert doc["ticks"] == 0 and doc["estop"]["source"] == sig.lower(), doc["estop"]
    for motors in motors_at_close:
        for name, enables, disables, enabled in motors:
            assert not enabled, (step, name)
            if enables:
                assert disables >= 1, (step, name, enables, disables)
    if step == "loop:started":  # here the motors had been enabled
        assert motors_at_close and all(m[1] > 0 and m[2] > 0 for m in motors_at_close[-1])


def test_second_signal_in_shutdown_leaves_summary_and_report(tmp_path, monkeypatch):
    """The first signal ends the run in its first tick's place; the second arrives as the outputs are written."""
    monkeypatch.setenv(SIGNAL_AT_ENV, "shutdown:SIGINT")
    out = tmp_path / "twice"
    import os
    import signal

    from exoframe.runtime import session as S

    orig = S.Session.run

    def run(self, *a, **k):  # the first signal: during the loop (before the first tick)
        os.kill(os.getpid(), signal.SIGINT)
        return orig(self, *a, **k)

    monkeypatch.setattr(S.Session, "run", run)
    rc = main(["run", "--profile", "profiles/demo.toml", "--duration", "0.2", "--quiet", "--out", str(out)])
    assert rc == 130
    doc = json.loads((out / "summary.json").read_text())
    assert doc["estop"]["source"] == "sigint" and doc["stopped_early"] == "sigint"
    report = (out / "report.md").read_text()
    assert report.strip() and "sigint" in report.lower() or "e-stop" in report.lower()
