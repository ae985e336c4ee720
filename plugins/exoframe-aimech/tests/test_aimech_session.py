"""`exoframe run --master aimech --profile profiles/aimech-sim.toml`: the whole real driver, through CAN
frames on python-can's virtual bus, against the protocol simulator, in a full teleop session."""

import json
from pathlib import Path

import numpy as np

from exoframe.cli.main import main
from exoframe.profile import load_profile
from exoframe.runtime import RunOptions, build_session

PROFILE = Path(__file__).resolve().parents[3] / "profiles" / "aimech-sim.toml"


def test_cli_session_through_can_frames(tmp_path):
    out = tmp_path / "run"
    rc = main(["run", "--profile", str(PROFILE), "--master", "aimech", "--duration", "1.0", "--out", str(out),
               "--quiet"])
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["plugins"]["master"] == "aimech"
    assert s["ticks"] == 500 and s["faults"] == []
    # the slave follows the arm the simulated wearer moves through the motors (loose: a 1 s run)
    assert s["tracking_rms_m"] is not None and s["tracking_rms_m"] < 0.02
    rows = np.loadtxt(out / "trace.csv", delimiter=",", skiprows=1)
    assert np.all(np.isfinite(rows[:, 1:8]))  # the joint angles decoded from feedback frames


def test_session_frames_and_motors_disabled_at_the_end():
    prof = load_profile(PROFILE)
    s = build_session(prof, RunOptions(duration_s=0.4, record=False))
    dev = s.master.device
    seen = {}

    def grab(session, i, t):
        if i == 0:
            seen["sim"] = dev.simulator  # started with the device; released at close

    s.run(before_tick=grab)
    sim = seen["sim"]
    assert sim.frames_in > 7 * 200  # at least one command per motor per tick reached the simulated motors
    assert sum(j.missed_total for j in dev.driver.joints) < 0.05 * 7 * 200
    assert all(not m.enabled for m in sim.motors)  # shutdown disabled every motor
    assert not s.faults_master.faults


def test_the_wait_for_the_simulator_process_is_subtracted_once_on_either_compute_basis():
    # wall basis: the wait for the other process's replies is the world's time (sim_ns), taken out of the tick;
    # CPU basis (the sim clock's default): the wait is off the CPU, so already out, and must not be taken twice
    prof = load_profile(PROFILE)
    got = {}
    for basis in ("wall", "cpu"):
        s = build_session(prof, RunOptions(duration_s=0.4, record=False, compute_basis=basis))
        s.run()
        got[basis] = (s.master.device.sim_ns, s.loop.stats.compute_us[:s.loop.ticks_done].copy(),
                      s.summary()["tick_compute_basis"])
    assert got["wall"][2] == "wall" and got["cpu"][2] == "cpu"
    assert got["wall"][0] > 0 and got["cpu"][0] == 0
    for basis, (_, compute, _) in got.items():
        assert compute.min() > 0.0, f"{basis}: a tick's compute came out negative (a wait subtracted twice)"
