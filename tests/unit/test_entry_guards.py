"""The public methods that call their compiled pass through exoframe._kernels.common.entry (no dispatcher) check the
arrays they are handed themselves: a wrong dtype, a wrong shape or a non-array is a TypeError naming the
method, never float64 bytes read from an int or float32 array nor a read past the end of a short or 2-D one.
Plugins write into the framework's records in place: a plugin that tries to rebind a record's array gets an
AttributeError inside its call, which the station records as a plugin fault (the safe state follows), and the
array the station reads stays its own."""

import numpy as np
import pytest

from exoframe.exo.model import ExoModel
from exoframe.profile import new_profile
from exoframe.safety import faults as F
from exoframe.safety.master_envelope import MasterEnvelope

BAD = (np.zeros(7, dtype=np.float32), np.zeros(7, dtype=np.int64), [0.0] * 7, np.zeros(6), np.zeros((7, 1)))
IDS = ("float32", "int64", "list", "too short", "2-D")


def _demo_session():
    """The demo profile's in-process session, started (both stations)."""
    from pathlib import Path

    from exoframe.profile import load_profile
    from exoframe.runtime import RunOptions, build_session

    prof = load_profile(Path(__file__).resolve().parents[2] / "profiles/demo.toml")
    s = build_session(prof, RunOptions(duration_s=0.2, record=False))
    s.start()
    return s


def _tick(s, n: int) -> None:
    """``n`` ticks of both stations."""
    t = 0.0
    for _ in range(n):
        s.master.tick(t)
        s.slave.tick(t)
        t += s.clock.dt_s


def _shutdown(s) -> None:
    s.master.shutdown()
    s.slave.shutdown()


@pytest.mark.parametrize("bad", BAD, ids=IDS)
def test_exo_update_refuses_a_non_float64_reading(bad):
    exo = ExoModel(339.0, 256.0)
    exo.update(exo.home_q_rad)
    before = exo.jac.copy()
    with pytest.raises(TypeError, match="float64"):
        exo.update(bad)
    np.testing.assert_array_equal(exo.jac, before)  # nothing written


@pytest.mark.parametrize("bad", BAD, ids=IDS)
def test_master_envelope_refuses_non_float64_arrays(bad):
    env = MasterEnvelope(new_profile("t"), 0.001)
    ok = np.zeros(7)
    out = np.full(7, 7.0)
    for args in ((bad, ok, ok, out), (ok, bad, ok, out), (ok, ok, bad, out), (ok, ok, ok, bad)):
        with pytest.raises(TypeError, match="MasterEnvelope.apply"):
            env.apply(*args)
    np.testing.assert_array_equal(out, 7.0)
    assert env.apply(ok, ok, ok, out) == 0 and np.all(out == 0.0)


def test_slave_side_passes_refuse_non_float64_arrays():
    pytest.importorskip("exoframe_pybullet")
    from exoframe.kinds.pose_mapping import PoseTarget
    from exoframe.kinds.slave import SlaveContext
    from exoframe.kinematics.arm_model import ArmModel
    from exoframe.kinematics.newton import DampedNewtonIK
    from exoframe.safety.slave_kinematics import EEKinematics
    from exoframe_pybullet.slave import PybulletSlave

    s = PybulletSlave(PybulletSlave.Config(robot="panda"), SlaveContext(dt_s=0.002))
    s.start()
    try:
        arm = ArmModel.from_slave(s)
        q = s.q_start_rad.copy()
        with pytest.raises(TypeError, match="PybulletSlave.command"):
            s.command(q.astype(np.float32), np.zeros(7))
        with pytest.raises(TypeError, match="PybulletSlave.command"):
            s.command(q, [0.0] * 7)
        with pytest.raises(TypeError, match=r"PybulletSlave.command .*shape \(7,\)"):
            s.command(q[:6].copy(), np.zeros(7))
        np.testing.assert_array_equal(s._q_cmd, s.q_start_rad)  # the stored command is untouched
    finally:
        s.close()
    p, rot = arm.fk(q)
    ik, out = DampedNewtonIK(arm), np.zeros(7)
    with pytest.raises(TypeError, match="DampedNewtonIK.solve"):
        ik.solve(p.astype(np.float32), rot, q, out)
    with pytest.raises(TypeError, match="DampedNewtonIK.solve"):
        ik.solve(p, rot, q.astype(np.int64), out)
    with pytest.raises(TypeError, match="DampedNewtonIK.solve"):
        ik.solve(p, rot[:2].copy(), q, out)  # a (2, 3) rotation
    with pytest.raises(TypeError, match="DampedNewtonIK.solve"):
        ik.solve(p, rot, q[:5].copy(), out)
    assert ik.solve(p, rot, q, out)
    kin = EEKinematics(arm)
    with pytest.raises(TypeError, match="EEKinematics"):
        kin(q.tolist(), np.zeros((3, 7)), np.zeros(3))
    with pytest.raises(TypeError, match=r"EEKinematics .*jac_out \(3, 7\)"):
        kin(q, np.zeros((3, 6)), np.zeros(3))
    pt = PoseTarget(orient=True)
    with pytest.raises(TypeError, match="PoseTarget.evaluate"):
        pt.evaluate(np.zeros(3, dtype=np.float32), np.array([0.0, 0, 0, 1]), np.zeros(3), np.zeros(4))
    with pytest.raises(TypeError, match="PoseTarget.evaluate"):
        pt.evaluate(np.zeros(3), np.array([0.0, 0, 1]), np.zeros(3), np.zeros(4))  # a 3-long quaternion


def test_jam_detector_refuses_non_float64_arrays():
    from exoframe.safety.config import JamSafety
    from exoframe.safety.jam import JamDetector

    jam = JamDetector(np.ones(7), JamSafety())
    ok = np.zeros(7)
    assert jam.update(0.0, ok, ok, ok, ok) == 0
    with pytest.raises(TypeError, match="JamDetector.update"):
        jam.update(0.0, ok, ok.astype(np.int64), ok, ok)
    with pytest.raises(TypeError, match="JamDetector.update"):
        jam.update(0.0, ok, ok, ok, ok, np.zeros(7, dtype=np.float32), ok)
    with pytest.raises(TypeError, match="JamDetector.update"):
        jam.update(0.0, ok, ok, np.zeros(4), None)


@pytest.mark.parametrize("replacement", [np.full(7, 1e3, dtype=np.float32), np.full(3, 1e3), np.full((7, 2), 1e3)],
                         ids=["float32", "too short", "2-D"])
def test_a_strategy_that_replaces_its_output_arrays_faults_the_master_into_its_safe_state(replacement):
    """The strategy cannot rebind tau_ff: the attempt raises inside compute(), a recorded fault and a safe
    torque (never float32 bytes read as float64, nor a read past the end), and the control law reads the
    station's own array."""
    s = _demo_session()
    m = s.master
    own = m.fout.tau_ff_nm
    real = m.feedback.compute

    def compute_replacing(fin, fout):
        real(fin, fout)
        fout.tau_ff_nm = replacement

    m.feedback.compute = compute_replacing
    _tick(s, 5)
    assert any(f.code == F.PLUGIN_EXCEPTION and "compute(): AttributeError" in f.message
               and "write into it in place: out.tau_ff_nm[:] = ..." in f.message for f in m.faults.faults)
    assert m.fout.tau_ff_nm is own
    assert m.safe
    assert np.all(np.abs(m.tau_cmd) <= m.envelope.tau_max_nm + 1e-12)
    _shutdown(s)


def test_sensor_check_refuses_a_non_float64_reading():
    from exoframe.safety.sensor_check import MasterSensorCheck

    exo = ExoModel(339.0, 256.0)
    chk = MasterSensorCheck(exo.q_min_rad, exo.q_max_rad, 0.002)
    q, dq = exo.home_q_rad.copy(), np.zeros(7)
    assert chk.check(q, dq, np.array([0.339, 0.256])) == 0
    for bad in BAD:
        with pytest.raises(TypeError, match="float64"):
            chk.check(bad, dq)
    with pytest.raises(TypeError, match="float64"):
        chk.check(q, dq, [0.339, 0.256])
    with pytest.raises(TypeError, match=r"arm_lengths_m of shape \(2,\)"):
        chk.check(q, dq, np.array([0.339]))


def test_bound_kinematics_equals_the_call_and_checks_once():
    pytest.importorskip("exoframe_pybullet")
    from exoframe.kinds.slave import SlaveContext
    from exoframe.kinematics.arm_model import ArmModel
    from exoframe.safety.slave_kinematics import EEKinematics
    from exoframe_pybullet.slave import PybulletSlave

    arm = ArmModel.from_slave(PybulletSlave(PybulletSlave.Config(robot="kuka_iiwa"), SlaveContext(dt_s=0.002)))
    for compiled in (True, False):
        kin = EEKinematics(arm, compiled_chain=compiled)
        q, jac, pos = np.zeros(7), np.zeros((3, 7)), np.zeros(3)
        run = kin.bind(q, jac, pos)
        ref_j, ref_p = np.zeros((3, 7)), np.zeros(3)
        for k in range(3):
            q[:] = 0.2 * k + np.linspace(-0.5, 0.5, 7)  # the bound arrays are read at each call
            run()
            kin(q, ref_j, ref_p)
            np.testing.assert_array_equal(jac, ref_j)
            np.testing.assert_array_equal(pos, ref_p)
        with pytest.raises(TypeError, match="EEKinematics"):
            kin.bind(q.astype(np.float32), jac, pos)


@pytest.mark.parametrize("replace", [lambda q: q.astype(np.float32), lambda q: q[:6].copy(),
                                     lambda q: np.zeros((7, 1))], ids=["float32", "too short", "2-D"])
def test_a_mapping_that_replaces_its_result_array_is_a_fault_and_the_slave_holds(replace):
    s = _demo_session()
    sl = s.slave
    own = sl.result.q_rad
    real = sl.mapping.map

    def map_replacing(sample, state, out):
        real(sample, state, out)
        out.q_rad = replace(out.q_rad)

    sl.mapping.map = map_replacing
    _tick(s, 5)
    assert any(f.code == F.PLUGIN_EXCEPTION and "AttributeError" in f.message
               and "write into it in place: out.q_rad[:] = ..." in f.message for f in sl.faults.faults)
    assert sl.result.q_rad is own and sl.holding
    _shutdown(s)


@pytest.mark.parametrize("field", ["q_rad", "dq_rad_s", "arm_lengths_m", "passive", "tau_measured_nm"])
def test_a_device_that_replaces_a_state_array_is_a_fault_and_its_array_is_untouched(field):
    s = _demo_session()
    m = s.master
    own = getattr(m.state, field)
    real = m.device.read

    def read_replacing(t, state):
        real(t, state)
        setattr(state, field, np.zeros((3, 3)))  # neither its dtype nor shape could be trusted

    m.device.read = read_replacing
    _tick(s, 5)
    assert any(f.code == F.PLUGIN_EXCEPTION and "read(): AttributeError" in f.message
               and f"write into it in place: state.{field}[:] = ..." in f.message for f in m.faults.faults)
    assert getattr(m.state, field) is own and m.safe
    assert np.all(np.isfinite(m.tau_cmd)) and np.all(np.abs(m.tau_cmd) <= m.envelope.tau_max_nm + 1e-12)
    _shutdown(s)


@pytest.mark.parametrize("field", ["q_rad", "wrench_n", "ee_quat_xyzw"])
def test_a_slave_that_replaces_a_state_array_is_a_fault_and_the_slave_holds(field):
    s = _demo_session()
    sl = s.slave
    own = getattr(sl.state, field)
    real = sl.slave.read

    def read_replacing(state):
        real(state)
        setattr(state, field, np.zeros(2, dtype=np.float32))

    sl.slave.read = read_replacing
    _tick(s, 6)
    assert any(f.code == F.PLUGIN_EXCEPTION and "read(): AttributeError" in f.message
               and f"write into it in place: state.{field}[:] = ..." in f.message for f in sl.faults.faults)
    assert getattr(sl.state, field) is own and sl.holding
    _shutdown(s)


@pytest.mark.parametrize("call", ["command", "step", "read"])
def test_a_slave_plugin_that_raises_is_a_fault_and_the_slave_holds(call):
    s = _demo_session()
    sl = s.slave
    real = getattr(sl.slave, call)
    raised = []

    def raising(*args):
        if not raised:
            raised.append(1)
            raise RuntimeError("bus timeout")
        return real(*args)

    setattr(sl.slave, call, raising)
    _tick(s, 6)  # never raises out of a tick
    assert raised and any(f"{call}(): RuntimeError: bus timeout" in f.message for f in sl.faults.faults)
    assert sl.holding
    _shutdown(s)
