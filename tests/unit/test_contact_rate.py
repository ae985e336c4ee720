"""``exoframe.control.contact_rate`` (opt-in): in contact the slave command carries no end-effector linear rate.

The 6 x n Jacobian is checked against central differences of pinocchio's forward kinematics (an independent
computation: the pass reads the compiled chain); the removal against its defining properties (no linear rate
left, the angular rate kept, the change the least-norm one: in J's row space). The station applies it only in
contact, and on the springy table it stops the C3 bounce that grows without it."""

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


def test_the_6xn_jacobian_is_the_forward_kinematics_derivative(panda):
    arm, kin, q0 = panda
    rng = np.random.default_rng(3)
    for q in (q0, q0 + rng.normal(scale=0.3, size=7)):
        j6 = np.zeros((6, 7))
        K.base_jacobian6(kin._chain, q, kin._R_bt, kin._p_b, np.zeros((6, 11)), j6, np.zeros(3))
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
    cr = ContactRate(kin, 7, enabled=True)
    assert cr.active
    for _ in range(20):
        q = q0 + rng.normal(scale=0.2, size=7)
        dq = rng.normal(scale=0.3, size=7)
        j6 = np.zeros((6, 7))
        K.base_jacobian6(kin._chain, q, kin._R_bt, kin._p_b, np.zeros((6, 11)), j6, np.zeros(3))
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


def test_inactive_without_a_compiled_chain_or_when_off(panda):
    _, kin, _ = panda
    assert not ContactRate(kin, 7, enabled=False).active
    assert not ContactRate(None, 7, enabled=True).active
    still = np.zeros(7)
    assert ContactRate(kin, 7, enabled=True).apply(np.zeros(7), still) == 0.0  # no rate: nothing removed
    assert np.all(still == 0.0)


def test_the_profile_switch_reaches_the_station_and_acts_only_in_contact():
    """A short contact run: with the switch the station's ContactRate acts on contact ticks only."""
    pytest.importorskip("exoframe_mujoco")
    from exoframe.experiments.contact import CONFIGS, run_contact
    from exoframe.profile import load_profile, update_profile

    prof = load_profile("profiles/demo.toml")
    on = update_profile(prof, safety={**prof.safety.model_dump(mode="json"),
                                      "slave": {**prof.safety.slave.model_dump(mode="json"),
                                                "contact_rate_removal": True}})
    assert on.safety.slave.contact_rate_removal and not prof.safety.slave.contact_rate_removal
    seen = {}
    import exoframe.control.contact_rate as M

    orig = M.ContactRate.apply

    def spy(self, q, dq):
        seen["n"] = seen.get("n", 0) + 1
        return orig(self, q, dq)

    M.ContactRate.apply = spy
    try:
        res = run_contact(on, 1.2, 500.0, configs={"C0": CONFIGS["C0"]}, slave="mujoco")
        touched = seen.get("n", 0)
        seen.clear()
        run_contact(prof, 1.2, 500.0, configs={"C0": CONFIGS["C0"]}, slave="mujoco")
    finally:
        M.ContactRate.apply = orig
    assert touched > 0 and seen == {}  # acted with the switch, never without
    assert touched < 300  # not on every tick of the 1.2 s run (600): only in contact (the first touch is ~0.77 s in)
    assert res["C0"]["bounce_peaks_n"]


def test_on_the_springy_table_it_stops_c3s_growing_bounce():
    """C3 on the elastic 1e5 N/m table, no delay, the layer on: the peaks after the second contact grow without
    it and do not with it (issue 30's condition; the grid is in docs/control.md)."""
    pytest.importorskip("exoframe_mujoco")
    from exoframe.experiments.stability import growing_after_second, run_stability
    from exoframe.profile import load_profile, update_profile

    prof = load_profile("profiles/demo.toml")
    on = update_profile(prof, safety={**prof.safety.model_dump(mode="json"),
                                      "slave": {**prof.safety.slave.model_dump(mode="json"),
                                                "contact_rate_removal": True}})
    case = [("C3", "elastic", 1e5, 0, True)]
    off_peaks = run_stability(prof, case, workers=1, plot_cases=lambda c: False)["cases"][0]["bounce_peaks_n"]
    on_case = run_stability(on, case, workers=1, plot_cases=lambda c: False)["cases"][0]
    assert growing_after_second(off_peaks), off_peaks
    assert not growing_after_second(on_case["bounce_peaks_n"]), on_case["bounce_peaks_n"]
    assert on_case["reflex_trips"] == 0 and on_case["min_port_energy_j"] >= -1e-3
