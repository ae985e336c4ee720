"""The contact experiment's slave choice (``--slave``), its time series and its plot (short runs)."""

from __future__ import annotations

import pytest

pytest.importorskip("exoframe_pybullet")

from exoframe.cli.main import main  # noqa: E402
from exoframe.experiments.contact import plot, run_contact  # noqa: E402
from exoframe.profile import load_profile  # noqa: E402


def test_a_chosen_slave_and_config_run_and_give_series_and_the_plot(demo_profile_path, tmp_path):
    prof = load_profile(demo_profile_path)
    series: dict = {}
    cfg = {"robot": "panda", "control_mode": "impedance"}
    r = run_contact(prof, duration_s=0.1, configs={"C0": "none", "C3": "force-blend"}, series=series,
                    slave="pybullet", slave_config=cfg)
    assert r["params"]["slave"] == "pybullet" and r["params"]["slave_config"] == cfg
    for key in ("peak_force_n", "rms_force_n", "free_rms_error_m", "contact_ticks", "free_ticks", "alpha_min",
                "faults"):
        assert key in r["C0"] and key in r["C3"]
    assert set(series) == {"C0", "C3"}
    assert series["C0"]["force_n"].shape == (50,) and series["C3"]["slave_m"].shape == (50, 3)
    files = plot(series, tmp_path)
    assert files[0].is_file() and files[0].stat().st_size > 1000
    # without a config the profile's own slave config is used when it names the same plugin
    r2 = run_contact(prof, duration_s=0.02, configs={"C0": "none"}, slave="pybullet")
    assert r2["params"]["slave_config"] == {"robot": "panda", "control_mode": "impedance",
                                            "impedance": {"translational_stiffness_n_m": [800.0] * 3}}


def test_an_unknown_slave_name_is_refused_naming_the_installed_ones(capsys):
    with pytest.raises(SystemExit, match=r"'no-such-arm' is not a registered slave plugin; installed: .*pybullet"):
        main(["experiment", "contact", "--slave", "no-such-arm", "--duration", "0.1"])
