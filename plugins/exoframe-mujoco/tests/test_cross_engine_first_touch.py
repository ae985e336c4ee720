"""The first touch on a compliant table, on both engines: the dynamic contact the static 10 N push does not see.

The Panda in the impedance mode (the contact experiment's 800 N/m) is driven by the same target path on both
engines: from the ready pose straight down at 30 mm/s until the target is 28 mm lower, onto a table like the
contact experiment's (top 8 mm below the fingertips, ``contact_stiffness_n_m`` 3e4, ``contact_damping_n_s_m``
60; ``exoframe/experiments/contact.py``).

- **The wrench is the contact impulse, on both engines.** Over the first 30 ms of contact the joints'
  generalized momentum balance, ``M dq_change - sum (tau - bias) dt = sum J^T W dt``, holds with the wrench
  ``W`` each slave reports (force and moments about the end-effector, base frame, MuJoCo's averaged over the
  tick's substeps), within 2 %: a wrong sign or frame leaves a residual of the impulse's order, a force 10 %
  off one of 11 %.
- **The engines' contacts differ in restitution.** MuJoCo's contact is the stated spring and damper
  (``exoframe_mujoco.model.spring_contact``): on 60 N s/m the hand comes back at about half its approach speed,
  on 600 N s/m it barely does. pybullet's first touch is inelastic whatever the stated damping: its solver
  removes the approach speed in a few steps, and the hand does not come back (docs/control.md, "MuJoCo").
"""

from __future__ import annotations

import mujoco
import numpy as np
import pybullet as p
import pytest
from exoframe_mujoco.slave import MujocoSlave

from exoframe.kinds.slave import SlaveContext, SlaveState
from exoframe.kinematics import ArmModel, DampedNewtonIK, quat_xyzw_to_matrix
from exoframe_pybullet.slave import PybulletSlave

DT = 0.002
APPROACH_M_S = 0.03  # the contact experiment's operator reaches the table at about 3 cm/s
DEPTH_M = 0.028  # how far below the start the target goes (20 mm below the table top)
IMPEDANCE = {"translational_stiffness_n_m": [800.0] * 3}  # the contact experiment's slave


#: the contact experiment's Hunt-Crossley damping factor (exoframe/experiments/contact.py: restitution 0.05 at 3 cm/s)
TABLE_DISSIPATION_S_M = 1.0 / (0.05 * 0.03)


def _table(damping_n_s_m: float, dissipation_s_m: float | None = None) -> dict:
    """The contact experiment's table (its top 8 mm below the Panda's fingertips at the ready pose); without a
    Hunt-Crossley term, a Kelvin-Voigt one."""
    ob = {"kind": "table", "top_m": 0.465, "center_xy_m": [0.35, 0.0], "half_size_xy_m": [0.25, 0.4],
          "contact_stiffness_n_m": 3e4, "contact_damping_n_s_m": damping_n_s_m}
    if dissipation_s_m is not None:
        ob["contact_dissipation_s_m"] = dissipation_s_m
    return {"obstacles": [ob]}


def _mass_matrix(slave) -> np.ndarray:
    """The arm joints' mass matrix (7, 7), kg m^2, from the slave's engine at its current state."""
    if isinstance(slave, MujocoSlave):
        m = np.zeros((7, 7))
        mujoco.mj_fullM(slave.model, slave.data, m)
        return m
    q_all = [p.getJointState(slave.body_id, j, physicsClientId=slave.client_id)[0] for j in slave._movable]
    m_all = np.array(p.calculateMassMatrix(slave.body_id, q_all, physicsClientId=slave.client_id))
    return m_all[np.ix_(slave._arm_in_movable, slave._arm_in_movable)]


def _first_touch(cls, damping_n_s_m: float, duration_s: float = 0.6, dissipation_s_m: float | None = None) -> dict:
    """Drive ``cls``'s impedance Panda onto the table; per tick the hand's vertical speed, the reported wrench,
    the Jacobian, the mass matrix before the step, the joint rates before and after it and the drive's net
    torque (applied minus the compensated bias)."""
    s = cls(cls.Config(robot="panda", control_mode="impedance", impedance=IMPEDANCE),
            SlaveContext(dt_s=DT, scene=_table(damping_n_s_m, dissipation_s_m)))
    arm = ArmModel.from_slave(s)
    ik = DampedNewtonIK(arm)
    s.start()
    try:
        st = SlaveState(7)
        s.read(st)
        p0 = st.ee_pos_m.copy()
        rot = np.zeros((3, 3))
        quat_xyzw_to_matrix(st.ee_quat_xyzw, rot)
        q = np.array(s.q_start_rad)
        q_next = q.copy()
        drive = s.impedance_drive
        ticks = []
        for k in range(int(duration_s / DT)):
            assert ik.solve(np.array([p0[0], p0[1], p0[2] - min(APPROACH_M_S * k * DT, DEPTH_M)]), rot, q, q_next)
            dq_cmd = (q_next - q) / DT
            q[:] = q_next
            s.command(q.copy(), dq_cmd)
            dq_before = st.dq_rad_s.copy()
            mass = _mass_matrix(s)
            s.step()
            s.read(st)
            ticks.append({"vz": float((drive.jac[:3] @ st.dq_rad_s)[2]), "wrench": st.wrench_n.copy(),
                          "jac": drive.jac.copy(), "mass": mass, "dq0": dq_before, "dq1": st.dq_rad_s.copy(),
                          "tau_net": drive.tau - drive.bias})
    finally:
        s.close()
    force = np.array([np.linalg.norm(t["wrench"][:3]) for t in ticks])
    first = int(np.argmax(force > 0.5))
    assert first > 100, "the hand must reach the table after the approach, not start on it"
    v_in = ticks[first - 1]["vz"]
    v_back = max(t["vz"] for t in ticks[first:first + 40])  # the hand's fastest rise within 80 ms of the touch
    return {"ticks": ticks, "first": first, "v_in_m_s": v_in, "restitution": v_back / -v_in,
            "peak_n": float(force[first:first + 20].max())}


@pytest.fixture(scope="module")
def touches() -> dict:
    engines = (("mujoco", MujocoSlave), ("pybullet", PybulletSlave))
    kelvin_voigt = {(name, b): _first_touch(cls, b) for name, cls in engines for b in (60.0, 600.0)}
    hunt_crossley = {(name, "hc"): _first_touch(cls, 60.0, dissipation_s_m=TABLE_DISSIPATION_S_M)
                     for name, cls in engines}
    return {**kelvin_voigt, **hunt_crossley}


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_the_reported_wrench_is_the_contact_impulse_on_both_engines(touches, engine):
    """Generalized momentum over the tick before the touch and the first 30 ms of contact: ``sum M (dq1 - dq0)
    - sum (tau - bias) dt`` (what the contact must have given the joints) against ``sum J^T W dt`` (what the
    reported wrench gives them), within 2 % of the impulse on every joint. The residual that is left is the
    mass matrix taken at each tick's start and MuJoCo's second substep's torque (0.5 % here); the touch's
    impulse is over 4x the drive's over the window."""
    r = touches[(engine, 60.0)]
    window = r["ticks"][r["first"] - 1:r["first"] + 15]
    joints = sum(t["mass"] @ (t["dq1"] - t["dq0"]) - t["tau_net"] * DT for t in window)
    wrench = sum(t["jac"].T @ t["wrench"] * DT for t in window)
    drive = sum(t["tau_net"] * DT for t in window)
    assert np.linalg.norm(wrench) > 3.0 * np.linalg.norm(drive)  # the window is the contact's, not the drive's
    assert np.abs(joints - wrench).max() < 0.02 * np.abs(wrench).max(), (engine, joints, wrench)


def test_mujocos_touch_is_the_stated_damper_and_pybullets_is_inelastic(touches):
    """Both hands arrive at the same speed. MuJoCo's comes back at about half of it from the 60 N s/m table
    (0.55 measured) and barely from the 600 N s/m one (0.06): the stated damping acts. pybullet's does not
    come back from either (restitution below 0.02): its first touch is inelastic, so the feedback strategies
    on pybullet meet a contact that the stated 60 N s/m does not describe."""
    for b in (60.0, 600.0):
        assert touches[("mujoco", b)]["v_in_m_s"] == pytest.approx(-APPROACH_M_S, rel=0.1)
        assert touches[("pybullet", b)]["v_in_m_s"] == pytest.approx(-APPROACH_M_S, rel=0.1)
        assert abs(touches[("pybullet", b)]["restitution"]) < 0.02, touches[("pybullet", b)]["restitution"]
    e60, e600 = touches[("mujoco", 60.0)]["restitution"], touches[("mujoco", 600.0)]["restitution"]
    assert 0.4 < e60 < 0.7, e60
    assert e600 < 0.15, e600
    # tens of N on both, not impulses: the hand's 5.2 kg at 30 mm/s stopped within a few ticks
    for r in touches.values():
        assert 10.0 < r["peak_n"] < 60.0, r["peak_n"]


def test_on_the_experiments_table_neither_hand_comes_back(touches):
    """The contact experiment's table (3e4 N/m, 60 N s/m and the Hunt-Crossley 667 s/m): MuJoCo realises the
    Hunt-Crossley term, and its hand comes back at 0.03 of the approach speed (a free body's would at about
    1 / (alpha v_in) = 0.05; the impedance holds the hand down), against 0.54 from the same table without it;
    pybullet, which realises K and B only, at 0.001 as before. The first touches' peaks are within 1.5 x of each
    other (38 and 34 N)."""
    mj, pb = touches[("mujoco", "hc")], touches[("pybullet", "hc")]
    assert mj["v_in_m_s"] == pytest.approx(-APPROACH_M_S, rel=0.1)
    assert 0.0 <= mj["restitution"] < 1.0 / (TABLE_DISSIPATION_S_M * -mj["v_in_m_s"]), mj["restitution"]
    assert abs(pb["restitution"]) < 0.02
    assert max(mj["peak_n"], pb["peak_n"]) < 1.5 * min(mj["peak_n"], pb["peak_n"])
