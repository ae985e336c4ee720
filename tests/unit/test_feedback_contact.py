"""Closed-loop 7-DOF contact (exoframe experiment contact): real session, pinocchio exo, pybullet Panda, wall."""

import pytest

pytest.importorskip("pybullet")
pytest.importorskip("exoframe_pybullet")

from exoframe.experiments.contact import CONFIGS, format_table, run_contact  # noqa: E402
from exoframe.profile import load_profile  # noqa: E402


@pytest.fixture(scope="module")
def profile():
    from pathlib import Path

    return load_profile(Path(__file__).resolve().parents[2] / "profiles" / "demo.toml")


@pytest.mark.xfail(strict=True, reason="issue 17: the experiment's position-servoed Panda meets the wall with a "
                   "1.27 kN one-step impulse; the slave-side contact reflex (item 2) now trips on that first touch "
                   "in every configuration, so no feedback reaches the operator. The impedance-slave contact "
                   "experiment (item 4) that keeps forces below the reflex is not done yet")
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


@pytest.mark.slow
def test_all_four_strategies(profile, tmp_path):
    r = run_contact(profile, duration_s=6.0, out_dir=tmp_path)
    assert set(r) == set(CONFIGS) | {"params"}
    assert r["C3"]["peak_force_n"] < r["C0"]["peak_force_n"]
    assert (tmp_path / "C3" / "summary.json").is_file()
