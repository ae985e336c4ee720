"""Closed-loop 7-DOF contact (exoframe experiment contact): real session, pinocchio exo, pybullet Panda, wall."""

import pytest

pytest.importorskip("pybullet")
pytest.importorskip("exoframe_pybullet")

from exoframe.experiments.contact import CONFIGS, format_table, run_contact  # noqa: E402
from exoframe.profile import load_profile  # noqa: E402
from exoframe.testing import check_table3_directions  # noqa: E402


@pytest.fixture(scope="module")
def profile():
    from pathlib import Path

    return load_profile(Path(__file__).resolve().parents[2] / "profiles" / "demo.toml")


def test_force_feedback_reaches_the_operator(profile):
    r = run_contact(profile, duration_s=2.5, configs={"C0": "none", "C3": "force-blend"})
    c0, c3 = r["C0"], r["C3"]
    assert c0["contact_ticks"] > 0 and c0["peak_force_n"] > 5.0  # the slave does touch the wall
    assert c3["alpha_min"] == 0.25  # F_ref crossed F_safe: the strategy saw the slave's contact force
    assert c0["alpha_min"] == 1.0
    assert c3["contact_ticks"] < c0["contact_ticks"]  # and pushed the operator's hand back
    assert c0["faults"] == 0 and c3["faults"] == 0
    assert c0["free_rms_error_m"] is not None and c0["free_ticks"] > 50
    assert "C3" in format_table(r)


def test_the_hand_meets_the_table_with_tens_of_newtons_not_an_impulse(profile, tmp_path):
    """C0 on the default scene: the impedance slave's fingers touch the compliant table at a careful speed; the
    contact force is tens of N (below the 60 N reflex, so no fault), not the kN of a rigid one-step impulse."""
    r = run_contact(profile, duration_s=2.0, out_dir=tmp_path, configs={"C0": "none"})
    c0 = r["C0"]
    assert c0["contact_ticks"] > 50  # the hand does rest on the table
    assert 5.0 < c0["peak_force_n"] < 60.0
    assert c0["faults"] == 0
    assert (tmp_path / "C0" / "summary.json").is_file()
    assert set(CONFIGS) == {"C0", "C1", "C2", "C3"}


def test_table3_directions_on_the_7dof_loop(profile):
    """Table 3's directions with the default scene and operator, pybullet, 2.4 s (one contact lobe and a release).

    The contact force that feedback can shape is the sustained one (RMS over the contact ticks); the first-touch
    peak is the contact solver's response in the first 2-4 ms, before a reflected force can act, and is the same
    order for C0-C3 (tens of N, below the 60 N reflex). Margins (docs/control.md, "7-DOF closed loop"):
    C1: RMS < 0.7 x C0's, free-space excess over C0 < 0.25 x C2's; C2: RMS < 0.7 x C0's, free-space error
    > 2 x C0's; C3: RMS within 10 % of C2's and < 0.7 x C0's, free-space error < 0.6 x C2's; the sustained
    peak: C1 < 0.7 x C0's, C2 < 0.6 x C0's, C3 within 10 % of C2's and < 0.6 x C0's."""
    check_table3_directions(run_contact(profile, duration_s=2.4), "pybullet contact experiment")


def test_pybullets_first_touch_does_not_follow_the_table_stiffness(profile):
    """C0, first touch only: a spring contact would peak at v sqrt(k m), sqrt(10) = 3.2 times higher on a 1e5 N/m
    table than on a 1e4 N/m one. pybullet's peak is the same within 10 %: its contact solver removes the
    approach speed in a few steps (the stiffness only acts on penetration), so the first touch is the arm's
    momentum over a few ticks, and feedback, which acts a tick later, cannot lower it (docs/control.md)."""
    from exoframe.experiments.contact import DEFAULT_MASTER, run_one, table_scene

    peaks = [run_one(profile, "none", 0.8, 500.0, table_scene(stiffness_n_m=k), DEFAULT_MASTER)["peak_force_n"]
             for k in (1e4, 1e5)]
    assert min(peaks) > 10.0
    assert abs(peaks[1] / peaks[0] - 1.0) < 0.1
