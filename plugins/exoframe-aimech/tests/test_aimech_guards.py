"""Guards on what the AIMech driver reads: error / remote frames, malformed replies, reported temperatures."""

from __future__ import annotations

import sys
from pathlib import Path

import can
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from aimech_helpers import FITS, sim_config  # noqa: E402

from exoframe_aimech import damiao_protocol as dm  # noqa: E402
from exoframe_aimech.config import AimechConfig  # noqa: E402
from exoframe_aimech.driver import AimechDriver  # noqa: E402
from exoframe_aimech.motor_sim import MotorSimulator  # noqa: E402

DT = 0.002
ELBOW = 3
CODE_MALFORMED, CODE_OVER_TEMPERATURE = 41, 42  # driver.py's local fault codes
MAX_MALFORMED = 3  # the default max_malformed_replies
HOST_LIMIT_C = 80.0  # the default host-side temperature limit of every model (config.DEFAULT_TEMPERATURE_LIMIT_C)
PROFILE = Path(__file__).resolve().parents[3] / "profiles" / "aimech-sim.toml"


def elbow_feedback_bytes(q_motor_rad: float = 12.5, dq_motor_rad_s: float = 9.5) -> bytes:
    """A frame body that decodes as a healthy, enabled elbow (DM4340, CAN_ID 4) at ``q_motor_rad``."""
    _, _, data = dm.encode_feedback(0x14, dm.ERR_ENABLED, 4, q_motor_rad, dq_motor_rad_s, 0.0, 30.0, 30.0,
                                    (12.5, 10.0, 28.0))
    return bytes(data)


@pytest.fixture
def rig():
    cfg = sim_config()
    sim = MotorSimulator(cfg, DT).start()
    drv = AimechDriver(cfg, DT, FITS)
    drv.start()
    yield cfg, sim, drv
    drv.close()
    sim.close()


def _ticks(drv, n, t0=0.0):
    for k in range(n):
        drv.write(np.zeros(7))
        drv.read(t0 + k * DT)


def test_error_frames_never_decode_as_feedback(rig):
    cfg, sim, drv = rig
    _ticks(drv, 3)
    q_before = drv.q_rad[ELBOW]
    sim.inject("elbow_flexion", "error_frame", count=3, data=elbow_feedback_bytes())  # instead of its replies
    for k in range(3):
        drv.write(np.zeros(7))
        drv.read(0.1 + k * DT)
        assert abs(drv.q_rad[ELBOW] - q_before) < 0.05, drv.q_rad[ELBOW]   # never 12.5 rad
    assert drv.buses["dm"].error_frames == 3
    assert drv.joints[ELBOW].missed == 3 and drv.joints[ELBOW].malformed_total == 0 and drv.fault is None
    _ticks(drv, 2)
    assert drv.joints[ELBOW].missed == 0 and drv.fault is None


def test_remote_frames_are_neither_replies_nor_malformed(rig):
    cfg, sim, drv = rig
    _ticks(drv, 3)
    with can.Bus(interface="virtual", channel=cfg.buses[1].channel, receive_own_messages=False) as bus:
        for k in range(MAX_MALFORMED + 2):
            bus.send(can.Message(arbitration_id=0x14, is_extended_id=False, is_remote_frame=True, dlc=8))
            drv.write(np.zeros(7))
            drv.read((3 + k) * DT)  # the timeline continues: no jump that the node-silence check could see
    assert drv.joints[ELBOW].malformed_total == 0 and drv.fault is None
    assert drv.buses["dm"].remote_frames == MAX_MALFORMED + 2


def test_a_run_of_malformed_replies_faults(rig):
    cfg, sim, drv = rig
    n = MAX_MALFORMED
    sim.inject("wrist_flexion", "corrupt", count=n - 1)
    _ticks(drv, n)
    assert drv.fault is None and drv.joints[5].malformed == 0   # n - 1 in a row, then a good one: no fault
    sim.inject("wrist_flexion", "corrupt", count=n)
    _ticks(drv, n)
    assert drv.fault is not None and drv.fault.code == 6000 + CODE_MALFORMED, drv.fault
    assert drv.fault.joint == "wrist_flexion" and "malformed" in drv.fault.meaning


@pytest.mark.parametrize("joint, code", [("shoulder_rotation", 3000), ("elbow_flexion", 4000),
                                         ("wrist_deviation", 7000)])
def test_reported_over_temperature_faults_on_the_host_within_20_ms(rig, joint, code):
    cfg, sim, drv = rig
    _ticks(drv, 3)
    m = sim.motor(joint)
    sim.heat(joint, HOST_LIMIT_C + 5.0)        # hot, yet below the motor's own trip: only the host check sees it
    assert m.fault == 0
    n = 0
    while drv.fault is None and n < 10:  # 10 ticks = 20 ms
        drv.write(np.zeros(7))
        drv.read(0.1 + n * DT)
        n += 1
    assert drv.fault is not None and drv.fault.code == code + CODE_OVER_TEMPERATURE, drv.fault
    assert n * DT <= 0.020 and "temperature" in drv.fault.meaning and drv.fault.joint == joint
    assert m.fault == 0                 # the motor itself never tripped


def test_temperature_limits_can_be_lowered_never_raised():
    cfg = AimechConfig.model_validate({"temperature_limit_c": {"DM4310": 60.0}})
    assert cfg.temperature_limit_c == {"RS03": 80.0, "DM4340": 80.0, "DM4310": 60.0}
    for bad in (120.0, float("inf"), float("nan"), -1.0):
        with pytest.raises(ValueError, match=r"temperature_limit_c\['RS03'\].*<= 80 deg C"):
            AimechConfig.model_validate({"temperature_limit_c": {"RS03": bad}})


def test_error_frame_as_elbow_feedback_gives_no_torque_pulse():
    """The issue's case: a CAN error frame with id 0x14 (the elbow's MST_ID) whose data decode as elbow feedback
    at q = 12.5 rad arrives instead of the elbow's reply; before, the sensor check rejected it but the safe
    torque damped its velocity: a 13.4 N m one-tick pulse."""
    from exoframe.profile import load_profile
    from exoframe.runtime import RunOptions, build_session

    prof = load_profile(PROFILE)
    # the simulator in the stations' process (the profile's runs it in its own), so the test can inject into it
    in_process = dict(prof.plugins.master.config)
    in_process["simulator"] = dict(in_process["simulator"], process=False)
    s = build_session(prof, RunOptions(duration_s=0.5, record=False, master_config=in_process))
    dev = s.master.device
    taus: list[np.ndarray] = []
    orig_write = dev.write

    def write(tau):
        taus.append(np.array(tau, dtype=float))
        orig_write(tau)

    dev.write = write
    k_inject = 150
    st = {"sim": None}

    def before_tick(session, i, t):
        if i == k_inject:
            st["sim"] = dev.simulator
            # its next reply goes out as an error frame that decodes as the elbow at q = 12.5 rad, 9.5 rad/s
            st["sim"].inject("elbow_flexion", "error_frame", count=1, data=elbow_feedback_bytes())

    s.run(before_tick=before_tick)
    assert st["sim"] is not None and st["sim"].motor("elbow_flexion").error_frame_n == 0  # it was sent
    taus_a = np.array(taus)
    assert np.all(np.isfinite(taus_a))
    step = np.abs(np.diff(taus_a[k_inject - 2:k_inject + 5], axis=0)).max()
    assert step < 2.0, f"torque stepped {step:.2f} N m around the error frame"
    assert dev.driver.buses["dm"].error_frames >= 1


def test_a_persisting_fault_is_recorded_once_not_every_tick(rig):
    """A silent motor kept appending 'N consecutive missed replies' (a new record each tick, unbounded)."""
    cfg, sim, drv = rig
    cfg2 = cfg.model_copy(update={"reply_timeout_s": 0.005})
    drv.config = cfg2
    sim.inject("wrist_deviation", "silent")
    sim.heat("elbow_flexion", HOST_LIMIT_C + 5.0)
    _ticks(drv, cfg.max_missed_replies + 10)
    assert [f.code for f in drv.faults] == [4000 + CODE_OVER_TEMPERATURE, 7000 + 40], drv.faults
