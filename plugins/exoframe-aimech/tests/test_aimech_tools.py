"""Bus load numbers, the master plugin through its ABC, and the bring-up tools' refusals."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from aimech_helpers import sim_config  # noqa: E402

from exoframe.kinds import ArmLengthSensing, HardwareEstop, MasterContext, MasterState, TorqueSensing  # noqa: E402
from exoframe_aimech import cli, cli_parser  # noqa: E402
from exoframe_aimech.bus_load import BusOverloadError, bus_loads, check_bus_load, frame_bits  # noqa: E402
from exoframe_aimech.config import AimechConfig  # noqa: E402


def test_frame_bits_match_hand_count():
    # 8-byte standard frame: 1+11+1+1+1+4+64+15 = 98 stuffable, +1+2+7+3 = 111; 24 stuff bits at worst
    assert frame_bits(8, False, False) == 111 and frame_bits(8, False, True) == 111 + 97 // 4
    assert frame_bits(8, True, False) == 131 and frame_bits(8, True, True) == 131 + 117 // 4


def test_bus_load_refuses_with_numbers():
    cfg = AimechConfig(arm_sensor=None)
    loads = {bl.bus: bl for bl in check_bus_load(cfg, 500.0)}
    # reference: a 7-joint cycle costs 1.7-2.0 ms on one bus
    assert loads["rs"].wire_time_us_nominal + loads["dm"].wire_time_us_nominal == pytest.approx(1674.0)
    with pytest.raises(BusOverloadError, match=r"bus dm: .*88\.8 % nominal / 108\.0 % worst case"):
        check_bus_load(cfg, 1000.0)
    check_bus_load(cfg.model_copy(update={"bus_load_check": "nominal"}), 1000.0)
    assert max(bl.load_nominal for bl in bus_loads(cfg, 1000.0)) == pytest.approx(0.888, abs=1e-3)


def test_master_plugin_runs_against_simulator():
    from exoframe.profile import load_profile
    from exoframe_aimech.master import AimechMaster

    prof = load_profile(Path(__file__).parents[3] / "profiles" / "aimech-sim.toml")
    cfg = sim_config(arm_sensor={"bus": "dm"})
    dev = AimechMaster(cfg, MasterContext(profile=prof, dt_s=0.002, exo=None))
    assert isinstance(dev, ArmLengthSensing) and isinstance(dev, HardwareEstop) and isinstance(dev, TorqueSensing)
    st = MasterState()
    dev.start()
    try:
        for k in range(20):
            dev.read(k * 0.002, st)
            dev.write(np.zeros(7))
        assert st.fault_code == 0 and not st.estop
        np.testing.assert_allclose(st.arm_lengths_m, [0.339, 0.256], atol=1e-5)
        assert np.all(np.isfinite(st.tau_measured_nm))
        sim = dev.simulator
    finally:
        dev.close()
    assert all(not m.enabled for m in sim.motors)


def _run(argv, capsys):
    code = cli_parser.main(argv)
    return code, capsys.readouterr().out


def test_tools_scan_and_refusals(tmp_path, capsys, monkeypatch):
    cfg = sim_config()
    monkeypatch.setattr(cli, "_config", lambda args: cfg)
    code, out = _run(["aimech", "scan", "--simulate"], capsys)
    assert code == 0 and "elbow_flexion" in out and "hw 3 sw 5014" in out and "shoulder_rotation" in out

    real_rig = cli.Rig

    def rig_with(fault):
        class R(real_rig):
            def __init__(self, c, simulate):
                super().__init__(c, simulate)
                fault(self.sim)
        return R

    monkeypatch.setattr(cli, "Rig", rig_with(lambda s: s.inject("wrist_flexion", "over_current")))
    code, out = _run(["aimech", "enable", "wrist_flexion", "--simulate", "--seconds", "0.1"], capsys)
    assert code == 2 and "latched fault (over-current)" in out

    def moving(s):
        s.motor("elbow_flexion").dq = 0.5
    monkeypatch.setattr(cli, "Rig", rig_with(moving))
    code, out = _run(["aimech", "zero", "elbow_flexion", "--simulate"], capsys)
    assert code == 2 and "moving" in out

    def out_of_range(s):
        s.motor("elbow_flexion").q = 4.0
    monkeypatch.setattr(cli, "Rig", rig_with(out_of_range))
    code, out = _run(["aimech", "enable", "elbow_flexion", "--simulate", "--seconds", "0.1"], capsys)
    assert code == 2 and "outside its range" in out

    monkeypatch.setattr(cli, "Rig", rig_with(lambda s: None))
    code, out = _run(["aimech", "set-id", "wrist_flexion", "5", "--simulate"], capsys)
    assert code == 2 and "already answers" in out
    code, out = _run(["aimech", "zero", "wrist_flexion", "--simulate"], capsys)
    import re
    q = float(re.search(r"joint now reads (-?[0-9.]+) rad", out).group(1))
    assert code == 0 and abs(q) <= 25.0 / 65535 + 1e-4   # within one 16-bit step (truncation) of zero
