"""Franka slave: per-cycle logic against a simulated Panda state stream. No test opens a connection."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from exoframe.kinds.slave import SlaveContext, SlaveState
from exoframe.testing import check_slave
from exoframe_franka import panda_limits as L
from exoframe_franka.cycle import CycleState, TeleopCycle
from exoframe_franka.slave import FrankaSlave, connect_with_timeout

DT = 0.002


def sim_slave(**cfg):
    s = FrankaSlave(FrankaSlave.Config(backend="simulated", **cfg), SlaveContext(dt_s=DT))
    s.start()
    return s


@pytest.mark.parametrize("mode", ["impedance", "position"])
def test_conformance(mode):
    out = check_slave(lambda ctx: FrankaSlave(FrankaSlave.Config(backend="simulated", control_mode=mode), ctx))
    assert out["model_error_m"] == 0.0


def test_conformance_cartesian_impedance():
    """The kit's joint-space move under the compliant Cartesian law (its redundant joint follows only the
    null-space posture: 20 N m/rad, inside Franka's example range 0-100), given 2 s to settle."""
    cfg = FrankaSlave.Config(backend="simulated", cartesian={"nullspace_stiffness_nm_rad": 20.0})
    out = check_slave(lambda ctx: FrankaSlave(cfg, ctx), settle_steps=1000)
    assert out["model_error_m"] == 0.0


def test_step_target_is_shaped_within_the_limits():
    """A 0.5 rad target step at 500 Hz: the 1 kHz reference must respect the (scaled) velocity and
    acceleration limits, checked by finite differences of the emitted q_d stream."""
    scale = 0.5
    c = TeleopCycle(np.full(7, 600.0), np.full(7, 50.0), limit_scale=scale)
    st = CycleState()
    st.q[:] = L.READY_RAD
    c.reset(st.q)
    target = L.READY_RAD + 0.5 * np.array([1, 1, 1, -1, 1, 1, 1])
    qd = []
    for k in range(1500):
        if k % 2 == 0:
            c.set_target(target, np.zeros(7))
        c.step(st)
        st.q[:] = c.q_d  # a perfectly stiff robot
        qd.append(c.q_d.copy())
    qd = np.array(qd)
    v = np.diff(qd, axis=0) / L.CYCLE_S
    a = np.diff(v, axis=0) / L.CYCLE_S
    assert (np.abs(v).max(axis=0) <= scale * L.DQ_MAX_RAD_S * 1.001).all()
    assert (np.abs(a).max(axis=0) <= scale * L.DDQ_MAX_RAD_S2 * 1.01).all()
    assert np.allclose(qd[-1], target, atol=1e-6)  # and it got there


def test_500hz_stream_becomes_a_continuous_1khz_reference():
    """A ramp sampled at 500 Hz: the extrapolation makes both 1 kHz cycles of a target period advance
    equally (no staircase), i.e. q_d increments stay at v*dt."""
    c = TeleopCycle(np.full(7, 600.0), np.full(7, 50.0))
    st = CycleState()
    st.q[:] = L.READY_RAD
    c.reset(st.q)
    v = np.full(7, 0.2)
    inc = []
    prev = c.q_d.copy()
    for k in range(2000):
        t = k * L.CYCLE_S
        if k % 2 == 0:
            c.set_target(L.READY_RAD + v * t, v)
        c.step(st)
        st.q[:] = c.q_d
        inc.append((c.q_d - prev)[0])
        prev = c.q_d.copy()
    inc = np.array(inc[1000:])  # after the start transient
    assert np.allclose(inc, 0.2 * L.CYCLE_S, rtol=1e-3)


def test_tracks_a_joint_sinusoid_in_impedance_mode():
    s = sim_slave(control_mode="impedance")
    try:
        st = SlaveState(7)
        s.read(st)
        q0 = st.q_rad.copy()
        err = []
        for k in range(1500):
            t = k * DT
            q = q0 + 0.2 * np.sin(2 * np.pi * 0.5 * t) * np.ones(7)
            dq = 0.2 * 2 * np.pi * 0.5 * np.cos(2 * np.pi * 0.5 * t) * np.ones(7)
            s.command(q, dq)
            s.step()
            s.read(st)
            if k > 500:
                err.append(np.abs(st.q_rad - q).max())
        assert max(err) < 0.01
        assert (s._sim.max_tau_seen <= L.TAU_MAX_NM + 1e-9).all()
    finally:
        s.close()


def test_non_finite_target_is_rejected_and_the_robot_holds():
    s = sim_slave()
    try:
        st = SlaveState(7)
        s.read(st)
        q0 = st.q_rad.copy()
        for _ in range(100):
            s.command(np.full(7, np.nan), np.zeros(7))
            s.step()
        s.read(st)
        assert np.abs(st.q_rad - q0).max() < 1e-6
        assert s.cycle.rejected_targets == 100
    finally:
        s.close()


def test_external_wrench_is_reported_and_deflects_as_the_stiffness_says():
    """A static push in joint impedance mode: the slave reports it (the wrench on the robot) and settles at
    dq = K^-1 J^T F (closed form)."""
    s = sim_slave(control_mode="impedance")
    try:
        st = SlaveState(7)
        s.read(st)
        q0 = st.q_rad.copy()
        F = np.array([10.0, 0.0, -5.0, 0.0, 0.0, 0.0])
        s._sim.external_wrench[:] = F
        for _ in range(3000):
            s.command(q0, np.zeros(7))
            s.step()
        s.read(st)
        assert np.allclose(st.wrench_n, F)
        J = s._base_jacobian(st.q_rad)
        K = np.array(s.config.stiffness_nm_per_rad)
        expected = q0 + (J.T @ F) / K
        assert np.allclose(st.q_rad, expected, atol=2e-4)
    finally:
        s.close()


def test_a_push_on_the_robot_reads_with_libfranka_sign_in_the_state_and_the_opposite_in_wrench_n():
    """libfranka, franka/robot_state.h, on O_F_ext_hat_K: "Estimated external wrench (force, torque) acting on
    stiffness frame, expressed relative to the base frame. Forces applied by the robot to the environment are
    positive, while forces applied by the environment on the robot are negative." A hand pushing the robot's
    end-effector along +x (the environment on the robot) therefore reads O_F_ext_hat_K[0] < 0 in the simulated
    libfranka state, and SlaveState.wrench_n -- the wrench acting ON the robot, the pybullet convention --
    reads +x: the plugin negates libfranka's estimate."""
    s = sim_slave()
    try:
        push_on_robot = np.array([8.0, 0.0, -3.0, 0.0, 0.5, 0.0])
        s._sim.external_wrench[:] = push_on_robot
        s.step()
        np.testing.assert_array_equal(s._sim.read_once().wrench, -push_on_robot)  # libfranka's sign
        st = SlaveState(7)
        s.read(st)
        np.testing.assert_array_equal(st.wrench_n, push_on_robot)
        assert st.wrench_n[0] > 0
    finally:
        s.close()


def test_cartesian_impedance_push_settles_at_force_over_stiffness():
    """The default mode runs the shared CartesianImpedance through the torque interface of the 1 kHz cycle:
    a static 10 N push along base y on the simulated Panda moves the hand F / K = 50 mm (Franka example
    stiffness 200 N/m), closed form, within 5 %; every torque stays inside the datasheet limits."""
    from exoframe.slave_control import ImpedanceConfig

    s = sim_slave(cartesian=ImpedanceConfig(nullspace_stiffness_nm_rad=10.0))
    try:
        st = SlaveState(7)
        s.read(st)
        q0, p0 = st.q_rad.copy(), st.ee_pos_m.copy()
        s._sim.external_wrench[:] = [0.0, 10.0, 0.0, 0.0, 0.0, 0.0]
        for _ in range(4000):
            s.command(q0, np.zeros(7))
            s.step()
        s.read(st)
        d = st.ee_pos_m - p0
        assert d[1] == pytest.approx(10.0 / 200.0, rel=0.05)
        assert abs(d[0]) < 0.0025 and abs(d[2]) < 0.0025
        assert (s._sim.max_tau_seen <= L.TAU_MAX_NM + 1e-9).all()
    finally:
        s.close()


def test_missing_pylibfranka_gives_a_clear_error():
    pytest.importorskip  # noqa: B018 - documentation: this test only runs where pylibfranka is absent
    try:
        import pylibfranka  # noqa: F401
        pytest.skip("pylibfranka is installed here; this test covers machines without it")
    except ImportError:
        pass
    s = FrankaSlave(FrankaSlave.Config(robot_ip="192.0.2.1"), SlaveContext(dt_s=DT))
    with pytest.raises(ImportError, match=r"pylibfranka.*backend = \"simulated\""):
        s.start()


def test_connect_timeout_names_the_address():
    never = threading.Event()
    with pytest.raises(TimeoutError, match=r"robot at 192\.0\.2\.1 within 0\.05 s"):
        connect_with_timeout(lambda: never.wait(5.0), "192.0.2.1", 0.05)
    never.set()


def test_connect_error_is_wrapped():
    def boom():
        raise OSError("network unreachable")

    with pytest.raises(ConnectionError, match="could not connect to 192.0.2.1: network unreachable"):
        connect_with_timeout(boom, "192.0.2.1", 1.0)


def test_config_rejects_bad_values():
    with pytest.raises(Exception, match="stiffness_nm_per_rad"):
        FrankaSlave.Config(stiffness_nm_per_rad=[1.0, 2.0])
    with pytest.raises(Exception, match="backend"):
        FrankaSlave.Config(backend="ros")
