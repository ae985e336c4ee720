"""Issue 16, items 1 and 2: a NaN target never drives the slave, and a slave plugin's NaN reading is a fault.

* The Newton IK returns a non-finite, failed result for a NaN target (never its initial zeros).
* The slave station checks the mapping's target pose and result (q, residual), not only q; a non-finite one, or
  a target that stays out of reach (position residual above ``UNREACHED_RESIDUAL_M`` for ``UNREACHED_TIME_S``),
  is a fault and the slave holds its last commanded posture.
* A non-finite slave reading (q, dq, ee_pos, quaternion; the wrench may be NaN by contract) is a fault naming
  ``slave:<name>``; the slave holds, the master goes to its safe torque, ``summary.json`` is written; NaN on the
  first read raises an error naming the plugin.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pybullet")

from exoframe.exceptions import StartupError  # noqa: E402
from exoframe.profile import load_profile  # noqa: E402
from exoframe.runtime import RunOptions, build_session  # noqa: E402
from exoframe.runtime import slave as slave_station  # noqa: E402
from exoframe.safety import faults as F  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
NAN = float("nan")


def _session(duration_s=0.2, record=False, start=True):
    prof = load_profile(REPO / "profiles/demo.toml")
    s = build_session(prof, RunOptions(duration_s=duration_s, record=record))
    if start:
        s.start()
    return s


def _tick(s, n: int, t0: float = 0.0) -> float:
    t = t0
    for _ in range(n):
        s.master.tick(t)
        s.slave.tick(t)
        t += s.clock.dt_s
    return t


def _shutdown(s) -> None:
    s.master.shutdown()
    s.slave.shutdown()


# the IK -------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("compiled_chain", [True, False], ids=["compiled chain", "pinocchio"])
@pytest.mark.parametrize("where", ["position", "rotation"])
def test_newton_ik_gives_a_failed_non_finite_result_for_a_nan_target(compiled_chain, where):
    import pybullet_data

    from exoframe.kinematics import ArmModel, DampedNewtonIK

    arm = ArmModel.from_urdf(f"{pybullet_data.getDataPath()}/franka_panda/panda.urdf",
                             [f"panda_joint{i}" for i in range(1, 8)], "panda_grasptarget", "panda_link0",
                             locked_q={"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02})
    ik = DampedNewtonIK(arm, compiled_chain=compiled_chain)
    ready = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    p, rot = arm.fk(ready)
    p, rot = np.array(p, dtype=float), np.array(rot, dtype=float)
    q = np.zeros(7)
    assert ik.solve(p, rot, ready, q) and np.allclose(q, ready, atol=1e-6)  # a finite target: solved
    if where == "position":
        p[0] = NAN
    else:
        rot[0, 0] = NAN
    q[:] = 0.0
    assert not ik.solve(p, rot, ready, q)
    assert not np.isfinite(q).any(), q  # never the initial zeros (the issue: the Panda drove toward q = 0)
    assert not np.isfinite(ik.residual_m)


# the slave station: target and result -----------------------------------------------------------------
def _wrap_map(s, after):
    real = s.slave.mapping.map

    def mapped(sample, state, out):
        real(sample, state, out)
        after(out)

    s.slave.mapping.map = mapped


def _assert_slave_held(s, q_cmd_before):
    sl = s.slave
    assert sl.holding
    np.testing.assert_array_equal(sl.q_cmd, q_cmd_before)  # the last commanded posture


@pytest.mark.parametrize("field", ["target_pos_m", "target_quat_xyzw", "residual_m", "residual_rad", "q_rad"])
def test_a_non_finite_mapping_target_or_result_is_a_fault_and_the_slave_holds(field):
    s = _session()
    t = _tick(s, 20)
    sl = s.slave
    assert not sl.faults.active and not sl.holding
    q_cmd = sl.q_cmd.copy()

    def poison(out):
        if field in ("residual_m", "residual_rad"):
            setattr(out, field, NAN)
        else:
            getattr(out, field)[1] = NAN

    _wrap_map(s, poison)
    _tick(s, 1, t)
    faults = [f for f in sl.faults.faults if f.code == F.PLUGIN_NONFINITE]
    assert faults and faults[0].source == "mapping:scaled-pose", sl.faults.faults
    assert field.split("_")[0] in faults[0].message or field in faults[0].message
    _assert_slave_held(s, q_cmd)
    _tick(s, 5, t + s.clock.dt_s)
    _assert_slave_held(s, q_cmd)
    assert s.master.safe  # the report's fault flag puts the master in its safe torque
    _shutdown(s)


def test_a_nan_master_pose_never_moves_the_slave_toward_zero():
    # the case end to end: a NaN in the target (here: the latched map's rotation, as a NaN
    # master_to_slave_rpy_rad gave) made the IK return zeros; now it is a fault and the slave holds
    s = _session()
    t = _tick(s, 20)
    sl = s.slave
    q0 = sl.state.q_rad.copy()
    q_cmd = sl.q_cmd.copy()
    sl.mapping.pose_target.a[0, 0] = NAN
    _tick(s, 200, t)
    assert any(f.code == F.PLUGIN_NONFINITE and f.source == "mapping:scaled-pose" for f in sl.faults.faults)
    _assert_slave_held(s, q_cmd)
    assert np.abs(sl.state.q_rad - q0).max() < 0.05  # it did not drive anywhere
    _shutdown(s)


def test_a_target_that_stays_out_of_reach_is_a_fault_but_a_partial_step_is_not():
    s = _session(duration_s=1.0)
    t = _tick(s, 20)
    sl = s.slave
    n_time = int(round(slave_station.UNREACHED_TIME_S / s.clock.dt_s))
    residual = [0.5 * slave_station.UNREACHED_RESIDUAL_M]

    def not_reached(out):
        out.reached = False
        out.residual_m = residual[0]

    _wrap_map(s, not_reached)
    # normal partial steps: not reached, a residual below the bound, for longer than the time
    t = _tick(s, 3 * n_time, t)
    assert not sl.faults.active and not sl.holding
    # out of reach for a short while, then back: not a fault
    residual[0] = 2.0 * slave_station.UNREACHED_RESIDUAL_M
    t = _tick(s, n_time // 2, t)
    residual[0] = 0.0
    t = _tick(s, 2, t)
    residual[0] = 2.0 * slave_station.UNREACHED_RESIDUAL_M
    t = _tick(s, n_time // 2, t)
    assert not sl.faults.active
    # sustained: a fault, and the slave holds
    t = _tick(s, n_time + 2, t)
    faults = [f for f in sl.faults.faults if f.code == slave_station.MAPPING_UNREACHED]
    assert faults and faults[0].source == "mapping:scaled-pose" and "out of reach" in faults[0].message
    assert sl.holding
    _shutdown(s)


def test_the_figure_eight_demo_has_no_unreached_ticks():
    s = _session(duration_s=2.0, record=True, start=False)
    s.run()
    summary = s.summary()
    assert summary["ik_unreached_ticks"] == 0 and summary["faults"] == []


# the slave station: readings ---------------------------------------------------------------------------
@pytest.mark.parametrize("field", ["q_rad", "dq_rad_s", "ee_pos_m", "ee_quat_xyzw"])
def test_a_non_finite_slave_reading_is_a_fault_naming_the_plugin_and_both_stations_go_safe(field):
    s = _session()
    t = _tick(s, 20)
    sl = s.slave
    real = sl.slave.read

    def read_nan(state):
        real(state)
        getattr(state, field)[0] = np.nan

    sl.slave.read = read_nan
    t = _tick(s, 1, t)
    q_cmd = sl.q_cmd.copy()
    faults = [f for f in sl.faults.faults if f.code == F.PLUGIN_NONFINITE]
    assert faults and faults[0].source == "slave:pybullet" and field in faults[0].message, sl.faults.faults
    assert np.isfinite(getattr(sl.state, field)).all()  # the last finite reading is kept, never the NaN
    assert np.isfinite(sl.report.q_rad).all() and np.isfinite(sl.report.ee_pos_m).all()
    _tick(s, 5, t)
    _assert_slave_held(s, q_cmd)
    assert s.master.safe
    assert np.isfinite(s.master.tau_cmd).all()
    _shutdown(s)


def test_a_slave_without_a_wrench_estimate_may_report_nan_wrench():
    s = _session()
    t = _tick(s, 20)
    sl = s.slave
    real = sl.slave.read

    def read_no_wrench(state):
        real(state)
        state.wrench_n[:] = np.nan  # SlaveState: NaN where the robot cannot estimate it

    sl.slave.read = read_no_wrench
    _tick(s, 10, t)
    assert not sl.faults.active and not sl.holding
    _shutdown(s)


def test_a_run_with_nan_slave_readings_still_writes_summary_json(tmp_path):
    s = _session(duration_s=0.5, record=True, start=False)
    real = s.slave.slave.read
    calls = [0]

    def read_nan_later(state):
        real(state)
        calls[0] += 1
        if calls[0] > 50:
            state.ee_pos_m[:] = np.nan  # the issue: this crashed at the end with no summary.json

    s.slave.slave.read = read_nan_later
    s.run()
    summary = s.write_outputs(tmp_path)
    data = json.loads((tmp_path / "summary.json").read_text())
    assert data["ticks"] == summary["ticks"] > 0
    assert any(f["source"] == "slave:pybullet" and f["code"] == F.PLUGIN_NONFINITE for f in data["faults"])


def test_nan_on_the_first_read_raises_naming_the_plugin():
    s = _session(start=False)
    real = s.slave.slave.read

    def read_nan(state):
        real(state)
        state.q_rad[2] = np.nan

    s.slave.slave.read = read_nan
    with pytest.raises(StartupError, match=r"slave:pybullet.*q_rad"):
        s.slave.start(0.0)
    _shutdown(s)
