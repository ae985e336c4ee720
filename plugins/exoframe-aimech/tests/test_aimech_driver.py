"""The real driver against the simulator over python-can's virtual bus: start-up, ticks, faults, shutdown."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from aimech_helpers import FITS, sim_config  # noqa: E402

from exoframe_aimech import damiao_protocol as dm  # noqa: E402
from exoframe_aimech import robstride_protocol as rs  # noqa: E402
from exoframe_aimech.driver import AimechDriver, StartupError  # noqa: E402
from exoframe_aimech.float_mapping import step  # noqa: E402
from exoframe_aimech.motor_sim import MotorSimulator  # noqa: E402

DT = 0.002


def _recv_id(bus, arb: int):
    """The next frame with id ``arb`` (the ADC node's frames share the DAMIAO bus)."""
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline:
        msg = bus.recv(0.1)
        if msg is not None and msg.arbitration_id == arb:
            return msg
    raise AssertionError(f"no frame with id 0x{arb:X}")


def _all_disabled(sim) -> bool:
    return all((not m.enabled) if m.protocol == "damiao" else m.rs_mode == rs.MODE_RESET for m in sim.motors)


@pytest.fixture
def rig():
    cfg = sim_config()
    sim = MotorSimulator(cfg, DT).start()
    drv = AimechDriver(cfg, DT, FITS)
    yield cfg, sim, drv
    drv.close()
    sim.close()


def test_startup_reads_registers_sets_timeouts_and_enables(rig):
    cfg, sim, drv = rig
    sim.motor("elbow_flexion").regs[dm.RID_VMAX] = 20.0   # a DM4340 whose VMAX is not the table's
    drv.start()
    assert drv.joints[3].limits_dm == (12.5, 20.0, 28.0)
    assert drv.joints[4].limits_dm == (12.5, 30.0, 10.0)
    assert drv.joints[3].firmware.startswith("hw 3 sw 5014")
    assert drv.joints[0].uid == sim.motor(0).uid
    units = round(cfg.motor_can_timeout_s / 50e-6)
    for m in sim.motors:
        if m.protocol == "damiao":
            assert m.regs[dm.RID_TIMEOUT] == units and m.enabled
        else:
            assert m.params[rs.P_CAN_TIMEOUT] == units and m.rs_mode == rs.MODE_RUN
    assert drv.fault is None
    np.testing.assert_allclose(drv.arm_lengths_m, [0.339, 0.256], atol=1e-5)
    drv.close()
    assert _all_disabled(sim)


def test_torque_moves_joint_and_conventions_match_simulator():
    cfg = sim_config(joints=[j.model_dump() | ({"direction": -1, "gear": 2.0} if j.name == "wrist_flexion" else {})
                             for j in sim_config().joints], torque_ramp_s=0.0)
    cfg = cfg.model_copy(update={"simulator": cfg.simulator.model_copy(update={"gravity": False})})
    with MotorSimulator(cfg, DT) as sim:
        drv = AimechDriver(cfg, DT, FITS)
        try:
            drv.start()
            tau = np.zeros(7)
            tau[5] = 1.0                       # joint torque on wrist_flexion (motor sees -0.5 N m)
            q0 = drv.q_rad[5]
            for k in range(100):
                drv.write(tau)
                drv.read(k * DT)
            m = sim.motor("wrist_flexion")
            assert drv.q_rad[5] > q0 + 0.05    # accelerated in the torque's direction at the joint
            lim = drv.joints[5].limits_dm
            # driver's joint angle vs the simulator's own joint state: one 16-bit step of the motor (over gear 2)
            assert abs(drv.q_rad[5] - m.q) <= step(-lim[0], lim[0], 16) / 2.0 + 1e-9
            assert m.tau_motor == pytest.approx(-0.5, abs=0.02)
            assert drv.tau_nm[5] == pytest.approx(1.0 - 2 * m.dq * 0.0,
                                                  abs=0.05 + 2 * drv.joints[5].kd_motor * abs(m.dq) * 2)
        finally:
            drv.close()


@pytest.mark.parametrize("kind", ["missing", "extra"])
def test_missing_or_extra_motor_is_named(kind):
    cfg = sim_config()
    kw = {"absent": ["wrist_deviation"]} if kind == "missing" else {"extra": [("rs", "RS03", 9)]}
    with MotorSimulator(cfg, DT, **kw):
        drv = AimechDriver(cfg, DT, FITS)
        with pytest.raises(StartupError) as e:
            drv.start()
    msg = str(e.value)
    if kind == "missing":
        assert "wrist_deviation (DM4310 id 7 on bus dm" in msg and "missing" in msg
    else:
        assert "unexpected robstride motor id 9 on bus rs" in msg


def test_position_out_of_range_refuses_before_enabling():
    cfg = sim_config()
    with MotorSimulator(cfg, DT) as sim:
        sim.motor("elbow_flexion").q = 4.0      # multi-turn lost: reads far outside [0, 2.53]
        drv = AimechDriver(cfg, DT, FITS)
        with pytest.raises(StartupError, match=r"elbow_flexion .* reads 4\.000 rad, outside its range"):
            drv.start()
        assert _all_disabled(sim)


def test_failure_after_enable_disables_every_motor():
    cfg = sim_config()
    with MotorSimulator(cfg, DT) as sim:
        sim.adc_silent = True                   # the ADC node never talks: start-up fails after enabling
        drv = AimechDriver(cfg, DT, FITS)
        with pytest.raises(StartupError, match="arm-length node"):
            drv.start()
        time.sleep(0.05)
        assert _all_disabled(sim)


@pytest.mark.parametrize("joint,kind,code,words", [
    ("elbow_flexion", "over_temperature", 4000 + 0xC, "rotor over-temperature"),
    ("wrist_pronation", "over_current", 5000 + 0xA, "over-current"),
    ("shoulder_abduction", "over_current", 2000 + 21, "over-current"),
    ("shoulder_flexion", "over_temperature", 1000 + 22, "over-temperature"),
])
def test_motor_errors_become_named_faults(rig, joint, kind, code, words):
    _, sim, drv = rig
    drv.start()
    sim.inject(joint, kind)
    for k in range(3):
        drv.write(np.zeros(7))
        drv.read(k * DT)
    assert drv.fault is not None and drv.fault.code == code
    assert drv.fault.joint == joint and words in drv.fault.meaning


def test_silent_motor_faults_after_repeated_misses_corrupt_frame_is_counted(rig):
    cfg, sim, drv = rig
    cfg2 = cfg.model_copy(update={"reply_timeout_s": 0.01})
    drv.config = cfg2
    drv.start()
    sim.inject("wrist_deviation", "corrupt", count=1)
    drv.write(np.zeros(7))
    drv.read(0.0)
    assert drv.joints[6].malformed_total == 1 and drv.joints[6].missed == 1 and drv.fault is None
    drv.write(np.zeros(7))
    drv.read(0.0)
    assert drv.joints[6].missed == 0          # a good reply resets the consecutive count
    sim.inject("wrist_deviation", "silent")
    for k in range(cfg.max_missed_replies):
        assert drv.fault is None
        drv.write(np.zeros(7))
        drv.read(k * DT)
    assert drv.fault.code == 7000 + 40 and "missed replies" in drv.fault.meaning


def test_a_motor_that_fell_silent_is_no_longer_waited_for_and_is_read_again_when_it_answers(rig):
    cfg, sim, drv = rig
    drv.start()
    dm_route = drv.joints[6].route
    sim.inject("wrist_deviation", "silent")
    for k in range(cfg.max_missed_replies):
        drv.write(np.zeros(7))
        assert dm_route.pending == 4  # still awaited while its misses are counted
        drv.read(k * DT)
    assert drv.fault.code == 7000 + 40 and drv.joints[6].missed == cfg.max_missed_replies
    drv.write(np.zeros(7))
    # its frame still goes out, but the tick waits only for the three DAMIAO joints that answer
    assert drv.joints[6].pending and dm_route.pending == 3
    drv.read(0.0)
    assert drv.joints[6].missed == cfg.max_missed_replies + 1 and drv.joints[5].missed == 0
    sim.inject("wrist_deviation", "restore")
    deadline = time.monotonic() + 2.0
    while drv.joints[6].missed and time.monotonic() < deadline:  # its next reply is read (possibly a tick late)
        drv.write(np.zeros(7))
        drv.read(0.0)
    assert drv.joints[6].missed == 0
    drv.write(np.zeros(7))
    assert dm_route.pending == 4  # answering again: awaited again


def test_motor_can_timeout_stops_motors_when_host_goes_quiet(rig):
    cfg, sim, drv = rig
    drv.start()
    time.sleep(cfg.motor_can_timeout_s * 2.5)
    assert _all_disabled(sim)
    assert sim.motor("elbow_flexion").fault == 0xD
    drv.write(np.zeros(7))
    drv.read(0.0)
    assert drv.fault is not None and drv.fault.code in (1000 + 30, 4000 + 0xD)


def test_estop_and_arm_lengths_follow_the_adc_node(rig):
    _, sim, drv = rig
    drv.start()
    sim.set_arm_lengths_mm(300.0, 240.0)
    sim.press_estop(True)
    for k in range(30):
        drv.write(np.zeros(7))
        drv.read(k * DT)
    assert drv.estop
    # 100 uV resolution through 20 / 16 mm/V fits: 2 um / 1.6 um
    np.testing.assert_allclose(drv.arm_lengths_m, [0.300, 0.240], atol=3e-6)
    assert drv.fault is None


def test_stale_arm_node_asserts_estop(rig):
    cfg, sim, drv = rig
    drv.start()
    sim.adc_silent = True
    time.sleep(0.03)
    drv.read(0.0)
    drv.read(cfg.arm_sensor.stale_s + 0.05)
    assert drv.estop and drv.fault.code == 8001


def test_simulator_accepts_special_commands_on_mode_ids(rig):
    cfg, sim, drv = rig
    import can

    with can.Bus(interface="virtual", channel=cfg.buses[1].channel, receive_own_messages=False) as bus:
        arb, ext, data = dm.encode_special(5, dm.ENABLE, mode="pos_vel")
        bus.send(can.Message(arbitration_id=arb, is_extended_id=ext, data=data))
        reply = _recv_id(bus, 0x15)
        assert reply.arbitration_id == 5 + 0x10 and dm.decode_feedback(reply.data, (12.5, 30, 10)).err == 1
        assert sim.motor("wrist_pronation").enabled
        arb, ext, data = dm.encode_special(5, dm.DISABLE)
        bus.send(can.Message(arbitration_id=arb, is_extended_id=ext, data=data))
        assert dm.decode_feedback(_recv_id(bus, 0x15).data, (12.5, 30, 10)).err == 0


def test_latched_fault_clears_only_when_cause_is_gone(rig):
    cfg, sim, drv = rig
    import can

    sim.inject("wrist_pronation", "over_temperature")
    with can.Bus(interface="virtual", channel=cfg.buses[1].channel, receive_own_messages=False) as bus:
        def send(code):
            arb, ext, data = dm.encode_special(5, code)
            bus.send(can.Message(arbitration_id=arb, is_extended_id=ext, data=data))
            return dm.decode_feedback(_recv_id(bus, 0x15).data, (12.5, 30, 10)).err

        assert send(dm.ENABLE) == 0xC          # latched: enable refused
        assert send(dm.CLEAR_ERROR) == 0xC     # still hot
        sim.cool("wrist_pronation")
        assert send(dm.CLEAR_ERROR) == 0
        assert send(dm.ENABLE) == 1
