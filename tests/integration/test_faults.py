"""Fault injection in the simulated session (sim exoskeleton + pybullet Panda): detection and safe-state times."""

import argparse
import json

import pytest

pytest.importorskip("pybullet")

from exoframe.cli import experiment_cmd  # noqa: E402
from exoframe.experiments import faults as FX  # noqa: E402
from exoframe.profile import load_profile  # noqa: E402
from exoframe.safety.jam import STILL_MISMATCH_TIME_S  # noqa: E402

PROFILE = "profiles/demo.toml"
TICK_MS = 2.0  # 500 Hz


@pytest.fixture(scope="module")
def profile():
    return load_profile(PROFILE)


def case(name):
    return next(c for c in FX.CASES if c.name == name)


#: each case's row from FX.run_case at the defaults, run once per module: the simulated clock makes a row a pure
#: function of its case, so a row test and test_every_fault_row assert on the same run (tests that patch the code
#: under test call FX.run_case themselves)
_ROWS: dict[str, dict] = {}
_run_case = FX.run_case


def row_of(profile, c) -> dict:
    if c.name not in _ROWS:
        _ROWS[c.name] = _run_case(profile, c)
    return _ROWS[c.name]


@pytest.mark.parametrize("name, detect_ms, safe_ms", [
    ("e-stop: hardware", 0.0, TICK_MS),         # both stations safe within one tick
    ("e-stop: SIGTERM", 0.0, TICK_MS),
    ("mapping returns NaN", 0.0, 2 * TICK_MS),  # slave holds at once; master safe one tick later via the report
    ("feedback raises", 0.0, 2 * TICK_MS),
    ("link silent", 5.0, 30.0),                 # 5 ms sample watchdog; 20 ms report watchdog drops feedback
])
def test_injected_fault_detected_and_safe_in_time(profile, name, detect_ms, safe_ms):
    row = row_of(profile, case(name))
    assert row["outcome"] == "ok", row
    assert row["detected_after_ms"] is not None and row["detected_after_ms"] <= detect_ms + 1e-6
    assert row["safe_after_ms"] is not None and row["safe_after_ms"] <= safe_ms + 1e-6


def test_a_silent_link_is_not_detected_before_its_timeout(profile):
    # a delay shorter than the watchdog is not a fault: detection exactly when the 5 ms timeout passes
    row = row_of(profile, case("link delay spike (40 ms)"))
    assert 4.0 <= row["detected_after_ms"] <= 6.0


def test_cli_json_rows(profile, capsys):
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers()
    experiment_cmd.add_experiments(sub, ["faults"])
    args = ap.parse_args(["faults", "--profile", PROFILE, "--only", "hardware", "--json"])
    assert args.func(args) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["fault"] for r in rows] == ["e-stop: hardware"]
    assert set(rows[0]) >= {"fault", "detected_after_ms", "safe_after_ms", "outcome"}


@pytest.mark.slow
def test_every_fault_row(profile, monkeypatch):
    # the experiment's own selection and loop, each row run once per module (rows the row tests ran are shared)
    def shared(prof, c, rate_hz=500.0):
        assert prof is profile and rate_hz == 500.0, "the experiment ran a case off the defaults"
        return row_of(prof, c)

    monkeypatch.setattr(FX, "run_case", shared)
    rows = FX.run_faults_experiment(profile)
    assert len(rows) == len(FX.CASES)
    by = {r["fault"]: r for r in rows}
    for name in ("motor fault code", "jammed slave joint", "e-stop: key", "e-stop: SIGINT",
                 "e-stop: link message", "mapping raises", "feedback returns NaN"):
        assert by[name]["outcome"] == "ok", by[name]
    assert by["jammed slave joint"]["detected_after_ms"] <= 2500.0


OPERATOR_MS = 20.0  # the operator-side rows' budget


def _aimech_or_skip(c):
    if c.master is not None:
        pytest.importorskip("exoframe_aimech")


@pytest.mark.parametrize("name", ["sensor glitch (impossible jump)", "CAN error frames", "malformed CAN replies",
                                  "motor over-temperature (host check)"])
def test_operator_side_reading_faults_end_safe_within_20_ms(profile, name):
    c = case(name)
    _aimech_or_skip(c)
    row = row_of(profile, c)
    assert row["outcome"] == "ok", row
    assert row["detected_after_ms"] <= OPERATOR_MS + 1e-6 and row["safe_after_ms"] <= OPERATOR_MS + 1e-6, row
    # the rejected / dropped reading never became a torque: no pulse on the way to the safe state
    assert row["master_torque_step_nm"] is not None and row["master_torque_step_nm"] < 1.0, row


def test_jammed_exoskeleton_joint_is_caught_by_the_master_jam_detector(profile):
    row = row_of(profile, case("jammed exoskeleton joint"))
    assert row["outcome"] == "ok", row
    # the still-joint timer: the jammed joint's torque moves nothing (issue 16: operator side within 20 ms)
    persist_ms = STILL_MISMATCH_TIME_S * 1e3
    assert persist_ms <= row["detected_after_ms"] <= persist_ms + TICK_MS + 1e-6, row
    assert row["safe_after_ms"] <= OPERATOR_MS, row


@pytest.mark.parametrize("name, source", [
    ("NaN target pose", "mapping:"),    # the slave station checks the mapping's target pose, not only q
    ("NaN slave reading", "slave:"),    # a recorded fault naming the slave plugin
])
def test_nan_target_pose_and_slave_reading_fault_and_hold(profile, name, source):
    row = row_of(profile, case(name))
    assert row["outcome"] == "ok", row
    # the slave holds at once; the master is safe one tick later (the report's fault flag)
    assert row["detected_after_ms"] <= TICK_MS + 1e-6 and row["safe_after_ms"] <= 2 * TICK_MS + 1e-6, row
    assert f"by {source}" in row["detail"] and "non-finite" in row["detail"], row
    if name == "NaN slave reading":
        assert "q_rad" in row["detail"], row


def test_a_forged_incarnation_is_never_adopted_and_never_moves_the_slave(profile):
    row = row_of(profile, case("forged incarnation"))
    assert row["outcome"] == "ok", row
    assert row["detected_after_ms"] == 0.0 and row["safe_after_ms"] == 0.0, row
    assert "used 0;" in row["detail"] and "peer incarnation 0x0" in row["detail"], row


def test_the_forged_incarnation_row_fails_when_the_filter_adopts_the_forger(profile, monkeypatch):
    # the row's own check is live: a filter that lets any new incarnation in (today's bug) makes it fail
    from exoframe.link import health as H

    monkeypatch.setattr(H.LinkHealth, "_handshake", lambda self, *a: True)
    row = FX.run_case(profile, case("forged incarnation"))
    assert row["outcome"] != "ok", row
