"""The slave-side contact reflex (safety layer) in a full in-process session: a hand that starts inside a
rigid wall. Real pybullet physics; the reflex is the station's, whatever the slave plugin."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("exoframe_pybullet")

from exoframe.profile import load_profile  # noqa: E402
from exoframe.runtime import RunOptions, build_session  # noqa: E402
from exoframe.safety.config import ContactReflexSafety, SafetyConfig  # noqa: E402
from exoframe.safety.contact_reflex import ContactReflex  # noqa: E402

#: the demo Panda's hand (ready pose) first touches a wall facing it at x = 0.3522 m: 0.352 m puts the hand a
#: fraction of a millimetre inside it, which pybullet resolves in the first step (an impulse of about 40 N)
WALL_INSIDE_M = 0.352
DT = 0.002


def _run(demo_profile_path, mode: str, force_max_n: float | None = None, duration_s: float = 0.4):
    prof = load_profile(demo_profile_path)
    if force_max_n is not None:
        prof = prof.model_copy(update={"safety": prof.safety.model_copy(
            update={"contact_reflex": ContactReflexSafety(force_max_n=force_max_n)})})
    opts = RunOptions(slave_config={"robot": "panda", "control_mode": mode}, duration_s=duration_s,
                      scene={"obstacles": [{"kind": "wall", "axis": "x", "surface_m": WALL_INSIDE_M}]},
                      rate_hz=1 / DT, clock="sim")
    s = build_session(prof, opts)
    s.run()
    rows, idx = s.trace.rows(), s.trace.index
    force = np.linalg.norm(rows[:, idx["f_x"]:idx["f_x"] + 3], axis=1)
    faults = s.summary()["faults"]
    return s, force, faults


def test_a_session_started_inside_a_wall_ends_in_a_reflex_not_in_a_sustained_push(demo_profile_path):
    """Impedance slave, reflex at 20 N (libfranka's setDefaultBehavior level): the reflex trips within 20 ms,
    the master goes to its safe torque, the slave holds at its measured pose and stops pushing (no force after
    20 ms); the peak (the first step's overlap) is tens of newtons. The position servo in the same scene, with
    the same reflex, keeps pushing: that is what the reflex cannot fix and the impedance slave does."""
    s, force, faults = _run(demo_profile_path, "impedance", force_max_n=20.0)
    reflex = [f for f in faults if f["code"] == "contact_reflex"]
    assert reflex and reflex[0]["t_s"] <= 0.020
    assert "limit 20 N" in reflex[0]["message"]
    assert s.master.safe  # the slave's fault flag put the master in its safe torque
    after = int(round(0.020 / DT))
    assert 10.0 < force.max() < 100.0
    assert force[after:].max() < 1.0
    _, force_pos, faults_pos = _run(demo_profile_path, "position", force_max_n=20.0)
    assert any(f["code"] == "contact_reflex" for f in faults_pos)
    assert force_pos[after:].min() > 20.0  # a stiff servo holding its measured pose still presses on


def test_reflex_thresholds_defaults_and_bounds():
    r = ContactReflex()
    assert r.config.force_max_n == 60.0 and r.config.torque_max_nm == 25.0
    assert not r.check(np.array([30.0, 40.0, 0.0, 0.0, 0.0, 0.0]))  # |F| = 50 N
    assert r.check(np.array([36.0, 48.0, 0.1, 0.0, 0.0, 0.0]))  # |F| = 60.0 N + a little
    assert r.force_n == pytest.approx(np.sqrt(36 ** 2 + 48 ** 2 + 0.01))
    assert r.check(np.array([0.0, 0.0, 0.0, 15.0, 20.0, 0.1]))  # |M| > 25 N m
    assert not r.check(np.full(6, np.nan))  # not estimated: no trip, no crash
    with pytest.raises(ValueError, match="force_max_n"):
        ContactReflexSafety(force_max_n=61.0)  # may be lowered, never raised
    with pytest.raises(ValueError, match="torque_max_nm"):
        SafetyConfig(contact_reflex={"torque_max_nm": float("nan")})
