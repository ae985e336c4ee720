"""``exoframe.control.contact_rate``: in contact the slave command carries no end-effector rate along the contact
normal (``"normal"``), or no linear rate at all (``"linear"``).

The 6 x n Jacobian is checked against central differences of pinocchio's forward kinematics (an independent
computation: the pass reads the compiled chain); the removal against its defining properties (no rate left
along what it removes, the rest kept, the change the least-norm one: in J's row space, numpy's pseudo-inverse).
The station applies it only in contact, and on the springy table it stops the C3 bounce that grows without
it."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("exoframe_pybullet")

from exoframe._kernels import contact_rate as K  # noqa: E402
from exoframe.control.contact_rate import ContactRate  # noqa: E402


@pytest.fixture(scope="module")
def panda():
    from exoframe.kinds.slave import SlaveContext
    from exoframe.kinematics.arm_model import ArmModel
    from exoframe.safety.slave_kinematics import EEKinematics
    from exoframe_pybullet.slave import PybulletSlave

    s = PybulletSlave(PybulletSlave.Config(robot="panda"), SlaveContext(dt_s=0.002))
    arm = ArmModel.from_slave(s)
    return arm, EEKinematics(arm), s.q_start_rad.copy()


def _rotvec(r: np.ndarray) -> np.ndarray:
    """The rotation vector of a small rotation matrix (log map)."""
    c = np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)
    th = np.arccos(c)
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    return w / 2.0 if th < 1e-12 else w * th / (2.0 * np.sin(th))


def _jacobian6(kin, q: np.ndarray) -> np.ndarray:
    """The kernel's 6 x n base-frame Jacobian at ``q`` (checked against finite differences below)."""
    j6 = np.zeros((6, 7))
    K.base_jacobian6(kin._chain, q, kin._R_bt, kin._p_b, np.zeros((6, 11)), j6, np.zeros(3))
    return j6


def test_the_6xn_jacobian_is_the_forward_kinematics_derivative(panda):
    arm, kin, q0 = panda
    rng = np.random.default_rng(3)
    for q in (q0, q0 + rng.normal(scale=0.3, size=7)):
        j6 = _jacobian6(kin, q)
        h = 1e-6
        fd = np.zeros((6, 7))
        for i in range(7):
            e = np.zeros(7)
            e[i] = h
            (pp, rp), (pm, rm) = arm.fk(q + e), arm.fk(q - e)
            fd[:3, i] = (pp - pm) / (2 * h)
            fd[3:, i] = _rotvec(rp @ rm.T) / (2 * h)  # base-frame angular velocity
        np.testing.assert_allclose(j6, fd, atol=1e-7)


def test_the_removal_leaves_no_linear_rate_keeps_the_angular_one_and_is_least_norm(panda):
    arm, kin, q0 = panda
    rng = np.random.default_rng(5)
    cr = ContactRate(kin, 7, "linear")
    assert cr.active
    for _ in range(20):
        q = q0 + rng.normal(scale=0.2, size=7)
        dq = rng.normal(scale=0.3, size=7)
        j6 = _jacobian6(kin, q)
        before = j6 @ dq
        out = dq.copy()
        speed = cr.apply(q, out)
        after = j6 @ out
        assert speed == pytest.approx(np.linalg.norm(before[:3]), rel=1e-12)
        # the damping d leaves at most d / (lambda_min + d) of the rate (lambda_min: J J^T's least eigenvalue)
        tol = 2.0 * K.DAMPING / np.linalg.eigvalsh(j6 @ j6.T)[0] * np.linalg.norm(before[:3])
        assert tol < 1e-3 * np.linalg.norm(before[:3])  # a usable posture: the damping is negligible
        assert np.linalg.norm(after[:3]) < tol
        np.testing.assert_allclose(after[3:], before[3:], atol=tol)
        # least norm: the change lies in J's row space (orthogonal to its null space)
        null = np.linalg.svd(j6)[2][6:]
        assert np.abs(null @ (dq - out)).max() < 1e-6 * np.linalg.norm(dq - out)
        # and it equals the pseudo-inverse's answer
        np.testing.assert_allclose(dq - out, np.linalg.pinv(j6) @ np.r_[before[:3], 0, 0, 0],
                                   atol=tol * np.linalg.norm(np.linalg.pinv(j6), 2))


def test_the_normal_mode_removes_only_the_rate_along_the_normal(panda):
    """``"normal"``: ``J_v dq`` loses exactly ``(n . v) n`` and keeps its tangential and angular parts; the change is
    numpy's pseudo-inverse of ``[(n . v) n; 0]``."""
    arm, kin, q0 = panda
    rng = np.random.default_rng(11)
    for _ in range(20):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        cr = ContactRate(kin, 7, "normal", surface_normal=3.0 * n)  # any length: normalised
        q = q0 + rng.normal(scale=0.2, size=7)
        dq = rng.normal(scale=0.3, size=7)
        j6 = _jacobian6(kin, q)
        before = j6 @ dq
        out = dq.copy()
        speed = cr.apply(q, out)
        after = j6 @ out
        vn = float(n @ before[:3])
        assert speed == pytest.approx(abs(vn), rel=1e-12)
        tol = 2.0 * K.DAMPING / np.linalg.eigvalsh(j6 @ j6.T)[0] * np.linalg.norm(before)
        assert abs(n @ after[:3]) < tol  # nothing left along the normal
        np.testing.assert_allclose(after[:3] - (n @ after[:3]) * n, before[:3] - vn * n, atol=tol)  # the slide
        np.testing.assert_allclose(after[3:], before[3:], atol=tol)
        np.testing.assert_allclose(dq - out, np.linalg.pinv(j6) @ np.r_[vn * n, 0, 0, 0],
                                   atol=tol * np.linalg.norm(np.linalg.pinv(j6), 2))
        np.testing.assert_allclose(cr.normal, n, atol=1e-15)


def test_the_change_is_scaled_to_keep_every_joint_within_its_cap(panda):
    """With caps at the command's own joint rates, the removal may not speed any joint up: the change is the
    least-norm one scaled by the largest s in [0, 1] that keeps every joint within max(cap, |dq|), and the speed
    returned is s |r|; with no caps it is the full change."""
    arm, kin, q0 = panda
    rng = np.random.default_rng(17)
    scaled = 0
    for _ in range(30):
        q = q0 + rng.normal(scale=0.3, size=7)
        dq = rng.normal(scale=0.3, size=7)
        cap = 0.5 * np.abs(dq)  # below some rates: those may keep their own speed, no more
        j6 = _jacobian6(kin, q)
        r = np.r_[(j6 @ dq)[2] * np.array([0.0, 0.0, 1.0]), 0, 0, 0]
        delta = np.linalg.pinv(j6) @ r
        lim = np.maximum(cap, np.abs(dq))
        # the independent answer: bisect on s for the largest feasible scale
        lo, hi = 0.0, 1.0
        if np.all(np.abs(dq - delta) <= lim):
            lo = 1.0
        else:
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if np.all(np.abs(dq - mid * delta) <= lim) else (lo, mid)
        out = dq.copy()
        speed = ContactRate(kin, 7, "normal", surface_normal=(0, 0, 1), dq_max_rad_s=cap).apply(q, out)
        assert np.all(np.abs(out) <= lim + 1e-12)
        # the kernel's damping d moves the change by at most about d / lambda_min of it
        tol = (4.0 * K.DAMPING / np.linalg.eigvalsh(j6 @ j6.T)[0] + 1e-9) * np.linalg.norm(delta) + 1e-12
        np.testing.assert_allclose(out, dq - lo * delta, atol=tol)
        assert speed == pytest.approx(lo * abs(r[2]), rel=1e-6, abs=1e-12)
        scaled += lo < 1.0
        full = dq.copy()
        ContactRate(kin, 7, "normal", surface_normal=(0, 0, 1)).apply(q, full)
        np.testing.assert_allclose(full, dq - delta, atol=tol)
    assert scaled >= 5, scaled  # the caps did bind in a fair share of the draws


def test_the_normal_comes_from_the_slave_first_then_the_stated_one(panda):
    """A tick the slave reports a normal uses it; a tick it reports none uses the stated one, or removes nothing
    (and is counted) without one."""
    _, kin, q0 = panda
    reported = {"n": np.array([1.0, 0.0, 0.0]), "ok": True}

    def normal_into(out):
        if reported["ok"]:
            out[:] = reported["n"]
        return reported["ok"]

    dq = np.full(7, 0.2)
    for stated, want in (((0.0, 0.0, 2.0), [0.0, 0.0, 1.0]), (None, None)):
        cr = ContactRate(kin, 7, "normal", normal_into, stated)
        reported["ok"] = True
        out = dq.copy()
        cr.apply(q0, out)
        np.testing.assert_array_equal(cr.normal, [1.0, 0.0, 0.0])
        reported["ok"] = False
        out = dq.copy()
        removed = cr.apply(q0, out)
        if want is None:
            assert removed == 0.0 and np.array_equal(out, dq) and cr.unknown_normal_ticks == 1
        else:
            np.testing.assert_array_equal(cr.normal, want)
            assert removed > 0.0 and cr.unknown_normal_ticks == 0


def test_bad_modes_and_normals_are_refused_with_what_is_allowed(panda):
    from exoframe.exceptions import ConfigError

    _, kin, _ = panda
    with pytest.raises(ConfigError, match="'auto', 'normal', 'linear', 'off'"):
        ContactRate(kin, 7, "tangent")
    with pytest.raises(ConfigError, match="surface_normal"):
        ContactRate(kin, 7, "normal")  # neither a reporting slave nor a stated normal
    for bad in ((0.0, 0.0, 0.0), (np.nan, 0.0, 1.0), (0.0, 1.0), (1.0, 0.0, 0.0, 0.0)):
        with pytest.raises(ConfigError, match="finite, non-zero 3-vector"):
            ContactRate(kin, 7, "normal", surface_normal=bad)
    big = ContactRate(kin, 7, "normal", surface_normal=(1e300, 1e300, 0.0))
    np.testing.assert_allclose(big._stated, [2 ** -0.5, 2 ** -0.5, 0.0])
    assert ContactRate(kin, 7, True).mode == "linear" and ContactRate(kin, 7, False).mode == "off"
    # "auto": "normal" when a normal is known, else off (no error: a real robot without one runs as before)
    assert ContactRate(kin, 7, "auto").mode == "off" and not ContactRate(kin, 7, "auto").active
    assert ContactRate(kin, 7, "auto", surface_normal=(0, 0, 1)).mode == "normal"
    assert ContactRate(kin, 7, "auto", lambda out: False).mode == "normal"


def test_the_profile_fields_validate_and_normalise():
    from exoframe.safety.config import SlaveSafety

    assert SlaveSafety().contact_rate_removal == "auto" and SlaveSafety().surface_normal is None
    assert SlaveSafety(contact_rate_removal=True).contact_rate_removal == "linear"
    assert SlaveSafety(surface_normal=[0, 0, 5]).surface_normal == [0.0, 0.0, 1.0]
    with pytest.raises(ValueError, match="'auto', 'normal', 'linear' or 'off'"):
        SlaveSafety(contact_rate_removal="tangent")
    with pytest.raises(ValueError, match="non-zero 3-vector"):
        SlaveSafety(surface_normal=[0, 0, 0])
    with pytest.raises(ValueError, match="at least 3"):
        SlaveSafety(surface_normal=[0, 1])
    for bad in ([0.0, float("nan"), 1.0], [float("inf"), 0.0, 0.0]):
        with pytest.raises(ValueError, match="finite"):
            SlaveSafety(surface_normal=bad)
    assert SlaveSafety(surface_normal=[1e200, 0, 1e200]).surface_normal == pytest.approx([2 ** -0.5, 0, 2 ** -0.5])


def test_normal_mode_on_a_slave_without_a_normal_is_refused_before_it_is_brought_up(monkeypatch):
    """The Franka plugin reports no contact normal: ``"normal"`` without ``surface_normal`` is a ConfigError
    before the robot is constructed; with a stated normal the check passes."""
    from exoframe.exceptions import ConfigError
    from exoframe.profile import load_profile, update_profile
    from exoframe.runtime import build as B

    class NoNormal:
        plugin_name = "franka"

    prof = load_profile("profiles/demo.toml")

    def with_slave(**kw):
        return update_profile(prof, safety={**prof.safety.model_dump(mode="json"),
                                            "slave": {**prof.safety.slave.model_dump(mode="json"), **kw}})

    with pytest.raises(ConfigError, match="surface_normal.*'linear' or 'off'"):
        B._check_contact_normal(with_slave(contact_rate_removal="normal"), NoNormal)
    B._check_contact_normal(with_slave(contact_rate_removal="normal", surface_normal=[0, 0, 1]), NoNormal)
    B._check_contact_normal(with_slave(contact_rate_removal="linear"), NoNormal)
    B._check_contact_normal(with_slave(), NoNormal)  # the default, "auto": off without a normal
    pytest.importorskip("exoframe_mujoco")
    from exoframe.registry import load_plugin

    B._check_contact_normal(with_slave(contact_rate_removal="normal"), load_plugin("slaves", "mujoco"))


def test_inactive_without_a_compiled_chain_or_when_off(panda):
    _, kin, _ = panda
    assert not ContactRate(kin, 7, "off").active
    assert not ContactRate(None, 7, "linear").active
    still = np.zeros(7)
    assert ContactRate(kin, 7, "linear").apply(np.zeros(7), still) == 0.0  # no rate: nothing removed
    assert np.all(still == 0.0)


def _with_removal(prof, mode):
    from exoframe.profile import update_profile

    return update_profile(prof, safety={**prof.safety.model_dump(mode="json"),
                                        "slave": {**prof.safety.slave.model_dump(mode="json"),
                                                  "contact_rate_removal": mode}})


def test_the_default_reaches_the_station_and_acts_only_in_contact_along_the_engines_normal():
    """A short contact run on MuJoCo (which reports its contacts' normal): the default ("auto") acts on contact
    ticks only, along the table's normal; ``"off"`` never acts."""
    pytest.importorskip("exoframe_mujoco")
    from exoframe.experiments.contact import CONFIGS, run_contact
    from exoframe.profile import load_profile

    prof = load_profile("profiles/demo.toml")
    assert prof.safety.slave.contact_rate_removal == "auto"
    seen = {"n": 0, "normals": []}
    import exoframe.control.contact_rate as M

    orig = M.ContactRate.apply

    def spy(self, q, dq):
        seen["n"] += 1
        out = orig(self, q, dq)
        seen["normals"].append(self.normal.copy())
        seen["mode"] = self.mode
        return out

    M.ContactRate.apply = spy
    try:
        res = run_contact(prof, 1.2, 500.0, configs={"C0": CONFIGS["C0"]}, slave="mujoco")
        touched, normals, mode = seen["n"], np.array(seen["normals"]), seen["mode"]
        seen["n"] = 0
        run_contact(_with_removal(prof, "off"), 1.2, 500.0, configs={"C0": CONFIGS["C0"]}, slave="mujoco")
    finally:
        M.ContactRate.apply = orig
    assert touched > 0 and seen["n"] == 0 and mode == "normal"  # acted by default, never with "off"
    assert touched < 300  # not on every tick of the 1.2 s run (600): only in contact (the first touch is ~0.77 s in)
    assert res["C0"]["bounce_peaks_n"]
    tilt = np.degrees(np.arccos(np.clip(normals[:, 2], -1.0, 1.0)))
    # the table's normal to the engine's few degrees (the fingers' mesh contacts), not the force friction tilts
    # by ~27 deg in this slide (docs/control.md)
    assert np.median(tilt) < 5.0 and tilt.max() < 10.0, (np.median(tilt), tilt.max())


def test_on_the_springy_table_it_stops_c3s_growing_bounce():
    """C3 on the elastic 1e5 N/m table, no delay, the layer on: the peaks after the second contact grow without
    the removal and do not with the default (issue 30's condition; the grid is in docs/control.md)."""
    pytest.importorskip("exoframe_mujoco")
    from exoframe.experiments.stability import growing_after_second, run_stability
    from exoframe.profile import load_profile

    prof = load_profile("profiles/demo.toml")
    case = [("C3", "elastic", 1e5, 0, True)]
    off_peaks = run_stability(_with_removal(prof, "off"), case, workers=1,
                              plot_cases=lambda c: False)["cases"][0]["bounce_peaks_n"]
    on_case = run_stability(prof, case, workers=1, plot_cases=lambda c: False)["cases"][0]
    assert growing_after_second(off_peaks), off_peaks
    assert not growing_after_second(on_case["bounce_peaks_n"]), on_case["bounce_peaks_n"]
    assert on_case["reflex_trips"] == 0 and on_case["min_port_energy_j"] >= -1e-3


def test_the_run_summary_states_the_removal_in_force(tmp_path):
    """summary.json's ``contact_rate_removal``: the mode in force, the normal's source and the ticks it acted on,
    for the default on pybullet (its contacts' normal), a stated normal, and "off"."""
    import json

    from exoframe.experiments.contact import CONFIGS, run_contact
    from exoframe.profile import load_profile, update_profile

    prof = load_profile("profiles/demo.toml")
    stated = update_profile(prof, safety={**prof.safety.model_dump(mode="json"),
                                          "slave": {**prof.safety.slave.model_dump(mode="json"),
                                                    "contact_rate_removal": "normal",
                                                    "surface_normal": [0.0, 0.0, 2.0]}})
    got = {}
    for name, p in (("auto", prof), ("stated", stated), ("off", _with_removal(prof, "off"))):
        out = tmp_path / name
        run_contact(p, 1.2, 500.0, out_dir=out, configs={"C0": CONFIGS["C0"]}, slave="pybullet")
        got[name] = json.loads((out / "C0" / "summary.json").read_text())["contact_rate_removal"]
    assert got["auto"]["mode"] == "normal" and got["auto"]["normal_source"] == "slave", got
    assert got["auto"]["ticks"] > 0 and got["auto"]["unknown_normal_ticks"] == 0
    assert got["stated"]["mode"] == "normal" and got["stated"]["normal_source"] == "slave"  # the slave's first
    assert got["off"] == {"mode": "off", "normal_source": None, "ticks": 0, "unknown_normal_ticks": 0}


def test_a_slave_without_a_normal_uses_the_stated_one_or_is_refused_before_it_is_built(monkeypatch):
    """The template slave reports no contact normal: with a stated ``surface_normal`` the run's summary says
    "stated"; ``"normal"`` without one is a ConfigError from ``build_session`` before the slave is constructed."""
    pytest.importorskip("example_slave")
    from example_slave.slave import ExampleSlave
    from exoframe.exceptions import ConfigError
    from exoframe.profile import load_profile, update_profile
    from exoframe.runtime import RunOptions, build_session

    prof = load_profile("profiles/demo.toml")

    def with_slave(**kw):
        return update_profile(prof, safety={**prof.safety.model_dump(mode="json"),
                                            "slave": {**prof.safety.slave.model_dump(mode="json"), **kw}})

    opts = RunOptions(duration_s=0.05, record=False, slave="example-slave", mapping="joint-copy")
    s = build_session(with_slave(contact_rate_removal="normal", surface_normal=[0, 0, 1]), opts)
    s.run()
    summ = s.summary()["contact_rate_removal"]
    assert summ["mode"] == "normal" and summ["normal_source"] == "stated" and summ["ticks"] == 0, summ
    built = []
    real_init = ExampleSlave.__init__

    def spy(self, *a, **kw):
        built.append(1)
        real_init(self, *a, **kw)

    monkeypatch.setattr(ExampleSlave, "__init__", spy)
    with pytest.raises(ConfigError, match="does not report one.*surface_normal"):
        build_session(with_slave(contact_rate_removal="normal"), opts)
    assert built == []  # refused before the robot was constructed
    auto = build_session(with_slave(), opts)  # the default, "auto": off without a normal, no error
    assert auto.summary()["contact_rate_removal"]["mode"] == "off" and built == [1]


def test_a_guard_refusing_in_the_station_closes_the_started_robot(monkeypatch):
    """A plugin whose class flags ReportsContactNormal without the method passes the pre-build check, and the
    station's ContactRate then refuses "normal": the robot, already started, is closed (not left energised)."""
    pytest.importorskip("example_slave")
    from example_slave.slave import ExampleSlave
    from exoframe.exceptions import ConfigError
    from exoframe.profile import load_profile, update_profile
    from exoframe.runtime import RunOptions, build_session

    closed = []
    monkeypatch.setattr(ExampleSlave, "reports_contact_normal", True, raising=False)  # the flag, no method
    real_close = ExampleSlave.close
    monkeypatch.setattr(ExampleSlave, "close", lambda self: (closed.append(1), real_close(self))[1])
    prof = load_profile("profiles/demo.toml")
    prof = update_profile(prof, safety={**prof.safety.model_dump(mode="json"),
                                        "slave": {**prof.safety.slave.model_dump(mode="json"),
                                                  "contact_rate_removal": "normal"}})
    with pytest.raises(ConfigError, match="surface_normal"):
        build_session(prof, RunOptions(duration_s=0.05, record=False, slave="example-slave", mapping="joint-copy"))
    assert closed, "the started slave was not closed"
