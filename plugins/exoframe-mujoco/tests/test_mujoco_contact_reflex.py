"""The station's contact reflex with the MuJoCo slave: a session whose hand starts inside a rigid wall ends
in a reflex, not in a sustained push (the same scene as the pybullet slave's test, on MuJoCo's contact)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from exoframe.profile import load_profile
from exoframe.runtime import RunOptions, build_session

ROOT = Path(__file__).resolve().parents[3]
DT = 0.002
#: the demo Panda's hand (ready pose) first touches a wall facing it at x = 0.3509 m on MuJoCo (measured: 0.35
#: m overlaps by 0.3-0.9 mm, 0.3515 m not at all; pybullet's contact margin touches at 0.3522 m): 0.349 m
#: starts it about 2 mm inside
WALL_INSIDE_M = 0.349


def test_a_session_started_inside_a_wall_ends_in_a_reflex():
    """Impedance slave, the profile's default reflex (60 N): MuJoCo resolves the overlap within a few steps,
    the reflex trips within 20 ms, the master goes to its safe torque, and the slave, holding at its measured
    pose, stops pushing (no force after 20 ms)."""
    prof = load_profile(ROOT / "profiles" / "demo.toml")
    opts = RunOptions(slave="mujoco", slave_config={"robot": "panda", "control_mode": "impedance"},
                      duration_s=0.4, rate_hz=1 / DT, clock="sim",
                      scene={"obstacles": [{"kind": "wall", "axis": "x", "surface_m": WALL_INSIDE_M}]})
    s = build_session(prof, opts)
    s.run()
    rows, idx = s.trace.rows(), s.trace.index
    force = np.linalg.norm(rows[:, idx["f_x"]:idx["f_x"] + 3], axis=1)
    reflex = [f for f in s.summary()["faults"] if f["code"] == "contact_reflex"]
    assert reflex and reflex[0]["t_s"] <= 0.020, (reflex, force[:12])
    assert s.master.safe
    after = int(round(0.020 / DT))
    assert force.max() > 60.0  # it did start inside: the overlap's first push is above the reflex level
    assert force[after:].max() < 1.0, force[after:].max()
