"""The aimech master passes exoframe.testing.check_master: the real driver over python-can's virtual bus
against the motor simulator the plugin starts itself (``simulate = true``)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from aimech_helpers import sim_config  # noqa: E402

from exoframe.profile import load_profile  # noqa: E402
from exoframe.testing import check_master  # noqa: E402
from exoframe_aimech.master import AimechMaster  # noqa: E402

#: has the rheostat calibration fits the device turns ADC voltages into arm lengths with
PROFILE = Path(__file__).resolve().parents[3] / "profiles" / "aimech-sim.toml"


def test_aimech_master_conforms():
    # the failing device: the same buses with no simulator answering, so start-up finds no motor
    out = check_master(lambda ctx: AimechMaster(sim_config(), ctx), profile=load_profile(PROFILE),
                       failing_factory=lambda ctx: AimechMaster(sim_config(simulate=False), ctx))
    assert out["senses_arm_length"] and out["arm_lengths_sensed"]
    assert "StartupError" in out["failed_start_error"]
