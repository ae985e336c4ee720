"""A compliant obstacle's MuJoCo contact is the stated spring and damper (``exoframe_mujoco.model.spring_contact``):
closed forms for a ball resting and ringing on it, and the Panda pressing the experiment's table."""

from __future__ import annotations

import math

import numpy as np
import pytest
from exoframe_mujoco.model import (
    ARM_CONAFFINITY,
    ARM_CONTYPE,
    COMPLIANT_IMPEDANCE,
    IMPRATIO,
    ContactModel,
    add_obstacles,
    arm_inverse_masses,
    friction_reference,
    spring_contact,
)

from exoframe.exceptions import ConfigError
from exoframe.kinds.scene import parse_scene

G = 9.81
#: the contact experiment's table (exoframe.experiments.contact.table_scene), stated here: plugins' tests import
#: only the public surface (tests/unit/test_import_rules.py)
TABLE_K_N_M = 3e4
_TABLE_SCENE = {"obstacles": [{"kind": "table", "top_m": 0.465, "center_xy_m": [0.35, 0.0],
                               "half_size_xy_m": [0.25, 0.4], "contact_stiffness_n_m": TABLE_K_N_M,
                               "contact_damping_n_s_m": 60.0}]}


def _ball_on_table(k_n_m, b_n_s_m, mu, mass_kg=2.0, radius_m=0.02, top_m=0.5, box=False):
    import mujoco

    ms = mujoco.MjSpec()
    ms.option.timestep = 0.001
    ms.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    ms.option.cone, ms.option.impratio = mujoco.mjtCone.mjCONE_ELLIPTIC, IMPRATIO  # as build_spec sets them
    body = ms.worldbody.add_body()
    body.pos = [0.5, 0.0, top_m + radius_m - 1e-7]  # touching (0.1 um: MuJoCo finds the contact), at rest
    body.add_freejoint()
    g = body.add_geom()
    g.name, g.mass = "ball", mass_kg
    g.type = mujoco.mjtGeom.mjGEOM_BOX if box else mujoco.mjtGeom.mjGEOM_SPHERE
    g.size = [radius_m] * 3 if box else [radius_m, 0, 0]
    g.contype, g.conaffinity = ARM_CONTYPE, ARM_CONAFFINITY
    scene = parse_scene({"obstacles": [{"kind": "table", "top_m": top_m, "lateral_friction": mu,
                                        "contact_stiffness_n_m": k_n_m, "contact_damping_n_s_m": b_n_s_m}]})
    add_obstacles(ms, scene, np.eye(3), np.zeros(3), ContactModel(0.002), arm_inverse_masses(ms.compile()))
    m = ms.compile()
    return m, mujoco.MjData(m)


@pytest.mark.parametrize("k_n_m,mu", [(1e4, 0.5), (3e4, 0.5), (1e5, 0.5), (3e4, 0.2), (3e4, 1.0)])
def test_a_ball_rests_at_its_weight_over_the_stiffness(k_n_m, mu):
    """Static: penetration m g / K and normal force m g, for any K and friction; the contact never vanishes
    once made."""
    import mujoco

    mass = 2.0
    m, d = _ball_on_table(k_n_m, 2.0 * math.sqrt(k_n_m * mass), mu, mass)  # critically damped: settles fast
    f6 = np.zeros(6)
    for _ in range(1000):
        mujoco.mj_step(m, d)
        assert d.ncon == 1
    mujoco.mj_contactForce(m, d, 0, f6)
    assert -d.contact[0].dist == pytest.approx(mass * G / k_n_m, rel=0.01)
    assert f6[0] == pytest.approx(mass * G, rel=1e-6)


def test_a_ball_rings_with_the_stated_damping():
    """Dynamic: put down at rest on the 3e4 N/m, 60 N s/m table (the experiment's), the ball overshoots its rest
    depth by exp(-pi zeta / sqrt(1 - zeta^2)), zeta = B / (2 sqrt(K m)), and rings at the damped frequency."""
    import mujoco

    k, b, mass = 3e4, 60.0, 2.0
    m, d = _ball_on_table(k, b, 0.5, mass)
    depth = []
    for _ in range(400):
        mujoco.mj_step(m, d)
        depth.append(-d.contact[0].dist if d.ncon else 0.0)
    depth = np.array(depth)
    zeta = b / (2.0 * math.sqrt(k * mass))
    rest = mass * G / k
    first_peak = int(np.argmax(depth[:200]))
    wd = math.sqrt(k / mass) * math.sqrt(1.0 - zeta ** 2)
    assert depth[first_peak] / rest - 1.0 == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1 - zeta ** 2)),
                                                           rel=0.1)
    assert (first_peak + 1) * m.opt.timestep == pytest.approx(math.pi / wd, rel=0.1)


@pytest.mark.parametrize("push_over_mu_mg,holds", [(0.6, True), (1.2, False)])
def test_friction_on_the_compliant_table_holds_below_mu_times_the_normal_force(push_over_mu_mg, holds):
    """A 2 kg box (4 corner contacts, each the 3e4 N/m spring) pushed sideways for 1 s: below mu m g it stays
    (it creeps at 0.7 mm/s, MuJoCo's soft friction; 24.5 mm/s with impratio 1), above it slides off at
    (F - mu m g) / m (impratio keeps the friction rows stiff while the normal rows are soft)."""
    import mujoco

    mass, mu = 2.0, 0.5
    m, d = _ball_on_table(3e4, 60.0, mu, mass, box=True)
    for _ in range(500):
        mujoco.mj_step(m, d)
    assert d.ncon == 4 and -d.contact[0].dist == pytest.approx(mass * G / (4 * 3e4), rel=0.01)
    d.xfrc_applied[1, 0] = push_over_mu_mg * mu * mass * G
    x0 = d.qpos[0]
    for _ in range(500):
        mujoco.mj_step(m, d)
    x_half = d.qpos[0]
    for _ in range(500):
        mujoco.mj_step(m, d)
    slid = d.qpos[0] - x0
    if holds:
        assert abs(d.qpos[0] - x_half) / 0.5 < 2e-3  # m/s, creep
    else:  # sliding: (F - mu m g) / m = 0.2 mu g, over 1 s about 0.5 m
        assert slid == pytest.approx(0.5 * 0.2 * mu * G, rel=0.1)


@pytest.mark.parametrize("damping_n_s_m", [60.0, 790.0])
def test_friction_rows_do_not_take_the_normal_damping(damping_n_s_m):
    """The pair's friction rows damp slip at MuJoCo's hard-constraint rate ``1 / h`` (``friction_reference``), not
    at the normal row's ``D / d`` ((1 - d) / d B A_hat): the 2 kg box pushed at 0.6 mu m g creeps at the same speed
    on the 60 and on the 790 N s/m table, and its slip never reverses. With the normal's damping it reversed 222 times
    in 0.4 s at 60 N s/m (the explicit damper overshooting each step), and at 790 N s/m the box slid off at
    0.6 m/s, lifting corners off the table: the stick-slip that made the Panda's fingers chatter."""
    import mujoco

    mass, mu = 2.0, 0.5
    m, d = _ball_on_table(3e4, damping_n_s_m, mu, mass, box=True)
    assert m.pair_solreffriction[0][1] == pytest.approx(-COMPLIANT_IMPEDANCE / m.opt.timestep)
    for _ in range(300):
        mujoco.mj_step(m, d)
    d.xfrc_applied[1, 0] = 0.6 * mu * mass * G
    slip = []
    for _ in range(500):
        mujoco.mj_step(m, d)
        assert d.ncon == 4
        slip.append(d.qvel[0])
    slip = np.array(slip[100:])  # after the push's first 0.1 s
    assert 0.0 < slip.min() and slip.max() < 2e-3  # m/s: the same creep, one direction
    mujoco.mj_forward(m, d)
    assert d.efc_KBIP[1, 1] == pytest.approx(1.0 / m.opt.timestep)  # a friction row's b, 1/s


def test_spring_contact_rejects_what_it_cannot_realise():
    with pytest.raises(ConfigError, match="A_hat > 0"):
        spring_contact(3e4, 60.0, 0.0)
    with pytest.raises(ConfigError, match="K > 0"):
        spring_contact(-1.0, 60.0, 1.0)
    with pytest.raises(ConfigError, match="timestep > 0"):
        friction_reference(0.01, 0.0)


def test_the_panda_presses_the_table_as_its_spring():
    """The experiment's table (3e4 N/m) under the impedance-mode Panda whose target is 20 mm into it: at rest every
    contact's normal force is K times its penetration (within 10 %), the reported wrench is their sum, and while
    the hand is held pressed the reported force never drops to zero (it did for 1-3 ticks every few ticks with the
    near-hard contact). The first touch may bounce: the arm on a 3e4 N/m, 60 N s/m spring is underdamped."""
    import mujoco
    from exoframe_mujoco.slave import MujocoSlave

    from exoframe.kinds.slave import SlaveContext, SlaveState

    s = MujocoSlave(MujocoSlave.Config(robot="panda", control_mode="impedance",
                                       impedance={"translational_stiffness_n_m": [800.0] * 3}),
                    SlaveContext(dt_s=0.002, scene=_TABLE_SCENE))
    s.start()
    st = SlaveState(s.n_dof)
    s.read(st)
    from exoframe.kinematics.arm_model import ArmModel
    from exoframe.kinematics.newton import DampedNewtonIK

    arm = ArmModel.from_slave(s)
    ik = DampedNewtonIK(arm)
    p0, R0 = arm.fk(st.q_rad)
    top = _TABLE_SCENE["obstacles"][0]["top_m"]
    q = st.q_rad.copy()
    forces = []
    for k in range(800):  # 0.6 s down to 20 mm below the top, then held
        target = p0.copy()
        target[2] = p0[2] + min(1.0, k / 300.0) * (top - 0.02 - p0[2])
        ik.solve(target, R0, q, q)
        s.command(q, np.zeros(s.n_dof))
        s.step()
        s.read(st)
        forces.append(float(np.linalg.norm(st.wrench_n[:3])))
    forces = np.array(forces)
    assert forces[0] == 0.0 and forces[-1] > 5.0
    assert forces[400:].min() > 0.5 * forces[-1]  # held (from 0.2 s after the target stops): never zero
    d, f6, total = s.data, np.zeros(6), 0.0
    assert d.ncon > 0
    for i in range(d.ncon):
        mujoco.mj_contactForce(s.model, d, i, f6)
        assert f6[0] == pytest.approx(TABLE_K_N_M * -d.contact[i].dist, rel=0.1)
        total += f6[0]
    assert st.wrench_n[2] == pytest.approx(total, rel=0.05)  # the table pushes the hand up (+z, base = world)
