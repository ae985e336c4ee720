"""The wearer slides the arm extensions mid-run: the station's model follows, with no restart and no fault."""

from pathlib import Path

import numpy as np

from exoframe.profile import load_profile
from exoframe.runtime import RunOptions, build_session

ROOT = Path(__file__).resolve().parents[2]


def test_model_follows_measured_arm_length_during_a_run():
    prof = load_profile(ROOT / "profiles/demo.toml")
    s = build_session(prof, RunOptions(duration_s=2.0, master_config={"arm_length_step": [0.5, 350.0, 245.0],
                                                                      "noise_rad": 0.0, "noise_rad_s": 0.0}))
    s.run()
    summ = s.summary()
    assert summ["faults"] == []
    ev = summ["events"]
    assert ev and all(e["kind"] == "arm_length" for e in ev)
    assert ev[0]["t_s"] >= 0.5
    exo = s.master.exo
    assert abs(exo.upper_arm_mm - 350.0) <= 0.5 and abs(exo.forearm_mm - 245.0) <= 0.5
    # the station's model and the worn arm agree on the hand position again (same q, same lengths)
    dev = s.master.device
    dev.arm.update(s.master.state.q_rad)
    exo.update(s.master.state.q_rad)
    assert np.linalg.norm(exo.ee_pos_m - dev.arm.ee_pos_m) < 0.6e-3
