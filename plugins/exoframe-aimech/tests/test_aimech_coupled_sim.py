"""The coupled motor simulator, its process on loopback buses, and the hold torque at enable."""

from __future__ import annotations

import socket
import sys
import time
from pathlib import Path

import can
import numpy as np
import pinocchio as pin
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from aimech_helpers import FITS, sim_config  # noqa: E402

from exoframe.exo.model import ExoModel  # noqa: E402
from exoframe_aimech import coupled_dynamics as cd  # noqa: E402
from exoframe_aimech.driver import AimechDriver  # noqa: E402
from exoframe_aimech.loopback_bus import LoopbackBus, pack_frame, unpack_frame  # noqa: E402
from exoframe_aimech.motor_sim import ROTOR_INERTIA, MotorSimulator  # noqa: E402
from exoframe_aimech.sim_process import SimulatorProcess  # noqa: E402

DT = 0.002


def test_socketcan_frame_layout_round_trips_ids_flags_and_data():
    for msg in (can.Message(arbitration_id=0x123, is_extended_id=False, data=b"\x01\x02"),
                can.Message(arbitration_id=0x1ABCDEF0, is_extended_id=True, data=bytes(range(8))),
                can.Message(arbitration_id=0x14, is_extended_id=False, is_error_frame=True, data=b"\xff" * 8),
                can.Message(arbitration_id=0x7FF, is_extended_id=False, is_remote_frame=True, dlc=8)):
        buf = pack_frame(msg)
        assert len(buf) == 16  # struct can_frame
        back = unpack_frame(buf)
        assert (back.arbitration_id, back.is_extended_id, back.is_error_frame, back.is_remote_frame, back.dlc) == \
            (msg.arbitration_id, msg.is_extended_id, msg.is_error_frame, msg.is_remote_frame, msg.dlc)
        assert bytes(back.data) == bytes(msg.data)
    # SocketCAN's id word: the EFF flag is bit 31
    assert int.from_bytes(pack_frame(can.Message(arbitration_id=5, is_extended_id=True))[:4], "little") == 0x80000005


def test_loopback_bus_stays_on_127_0_0_1_and_answers_its_last_sender():
    server = LoopbackBus(None)
    client = LoopbackBus(server.port)
    try:
        assert server._sock.getsockname()[0] == "127.0.0.1" == client._sock.getsockname()[0]
        assert server._sock.type == socket.SOCK_DGRAM
        with pytest.raises(can.CanError, match="no peer"):
            server.send(can.Message(arbitration_id=1, data=b"x"))  # no one spoke yet: nowhere to send
        client.send(can.Message(arbitration_id=0x201, is_extended_id=False, data=b"\x10\x20"))
        got = server.recv(1.0)
        assert got.arbitration_id == 0x201 and bytes(got.data) == b"\x10\x20"
        server.send(can.Message(arbitration_id=0x11, data=b"\x01" * 8))
        back = client.recv(1.0)
        assert back.arbitration_id == 0x11 and bytes(back.data) == b"\x01" * 8
        assert client.recv(0.0) is None
    finally:
        server.shutdown()
        client.shutdown()


def test_coupled_step_matches_the_mass_matrix_and_moves_the_other_joints():
    """One tick of elbow torque from rest (no gravity, no friction): every joint's speed change is
    dt M(q)^-1 tau, M from pinocchio's CRBA plus the rotors' reflected inertia (not the ABA the simulator uses);
    the shoulder joints move though only the elbow is driven."""
    cfg = sim_config()
    cfg = cfg.model_copy(update={"simulator": cfg.simulator.model_copy(update={"gravity": False})})
    sim = MotorSimulator(cfg, DT)
    for m in sim.motors:
        m.enabled = True
        m.rs_mode = 2  # run
        m.cmd = (0.0, 0.0, 0.0, 0.0, 0.0)
    sim._coulomb_per_j[:] = 0.0
    sim._coulomb_nm[:] = 0.0
    sim._visc[:] = 0.0
    elbow = sim.motor("elbow_flexion")
    elbow.cmd = (0.0, 0.0, 0.0, 0.0, 2.0)  # 2 N m at the motor (gear 1, direction +1 by default)
    q0 = np.array([m.q for m in sim.motors])
    sim._step_all()
    dq = np.array([m.dq for m in sim.motors])
    exo = ExoModel(339.0, 256.0)
    model = exo.model
    data = model.createData()
    mass = pin.crba(model, data, q0)
    mass = np.triu(mass) + np.triu(mass, 1).T
    mass += np.diag([ROTOR_INERTIA[j.motor] * j.gear ** 2 for j in cfg.joints])
    tau = np.zeros(7)
    tau[3] = elbow.joint.direction * elbow.joint.gear * 2.0
    expected = DT * np.linalg.solve(mass, tau)
    np.testing.assert_allclose(dq, expected, rtol=2e-2, atol=1e-6)
    assert np.abs(dq[:3]).max() > 0.05 * abs(dq[3])  # the shoulder feels the elbow's torque
    assert sim.steps == 1


def test_compiled_aba_is_pinocchios_aba_on_the_exo_model():
    """The simulator's compiled articulated-body pass against pinocchio's own ``aba`` on the same model (with the
    rotors' armature and gravity), at random states far from home; and a model it cannot take is refused by name."""
    model = ExoModel(339.0, 256.0).model
    model.armature = np.array([ROTOR_INERTIA[m] for m in ("RS03",) * 3 + ("DM4340",) + ("DM4310",) * 3])
    tables = cd.chain_tables(model)
    work, out = cd.aba_work(7), np.zeros(7)
    data = model.createData()
    rng = np.random.default_rng(21)
    for _ in range(50):
        q, dq, tau = rng.uniform(-2.5, 2.5, 7), rng.uniform(-6.0, 6.0, 7), rng.uniform(-20.0, 20.0, 7)
        cd.aba(*tables, q, dq, tau, work, out)
        ref = pin.aba(model, data, q, dq, tau)
        np.testing.assert_allclose(out, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
    with pytest.raises(ValueError, match="revolute"):
        cd.chain_tables(pin.buildModelFromXML(
            '<robot name="r"><link name="a"/><link name="b"><inertial><mass value="1"/>'
            '<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
            '<joint name="slide" type="prismatic"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>'
            '<limit lower="0" upper="1" effort="1" velocity="1"/></joint></robot>'))


def test_replies_wait_for_the_whole_tick_and_the_driver_holds_gravity_from_the_first_frame():
    cfg = sim_config(torque_ramp_s=1.0, request_timeout_s=1.0)  # a loaded machine answers late
    exo = ExoModel(339.0, 256.0)

    def hold(q):
        exo.update(q)
        return exo.gravity_nm.copy()

    with MotorSimulator(cfg, DT) as sim:
        drv = AimechDriver(cfg, DT, FITS)
        try:
            drv.start(hold)
            # the start-up exchange after enable carried G at the posture read before enable, not zero
            g = hold(np.array([m.q for m in sim.motors]))
            t_ff = np.array([m.cmd[4] * m.joint.direction * m.joint.gear for m in sim.motors])
            np.testing.assert_allclose(t_ff, g, atol=0.02)  # one 12-bit torque step of the RS03 (120 N m span)
            assert abs(g[3]) > 1.0  # the elbow's weight is a real load
            steps = sim.steps
            drv.write(np.zeros(7), g)  # ramp: the hold torque is sent whole, the rest (here -g) scaled
            drv.read(0.0)
            assert sim.steps == steps + 1  # seven commands, one coupled step
            assert drv.fault is None and all(j.missed == 0 for j in drv.joints)
        finally:
            drv.close()


def test_simulator_process_serves_the_driver_over_loopback():
    cfg = sim_config(request_timeout_s=1.0)
    t0 = time.monotonic()
    with SimulatorProcess(cfg, DT, fits=FITS) as proc:
        assert set(proc.ports) == {"rs", "dm"}
        drv = AimechDriver(proc.bus_config(), DT, FITS)
        try:
            drv.start()
            for k in range(50):
                drv.write(np.zeros(7))
                drv.read(k * DT)
            assert drv.fault is None and sum(j.missed_total for j in drv.joints) == 0
            np.testing.assert_allclose(drv.arm_lengths_m, [0.339, 0.256], atol=1e-5)
        finally:
            drv.close()
    assert proc.steps >= 50 and proc.frames_in > 7 * 50
    assert all(not m.enabled for m in proc.motors)  # the driver's close disabled them in the other process
    assert proc.busy_s > 0.0 and time.monotonic() - t0 < 60.0
