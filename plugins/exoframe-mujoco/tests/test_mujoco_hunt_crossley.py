"""A Hunt-Crossley surface (``contact_dissipation_s_m``) on MuJoCo is the stated law ``F = K x (1 + alpha dx/dt)``
(``exoframe_mujoco.surface_law``): a free ball meeting it comes back at the restitution of the law's own energy
balance, rests at ``m g / K``, and is never pulled."""

from __future__ import annotations

import math

import numpy as np
import pytest
from exoframe_mujoco.model import (
    ARM_CONAFFINITY,
    ARM_CONTYPE,
    IMPRATIO,
    ContactModel,
    add_obstacles,
    arm_inverse_masses,
)
from exoframe_mujoco.surface_law import surface_contact_law
from scipy.optimize import brentq

from exoframe.kinds.scene import parse_scene

K_N_M = 3e4
MASS_KG = 2.0


def _ball(alpha_s_m: float, gravity: bool, box: bool = False, translate_only: bool = False, mu: float = 0.5):
    """A 2 kg ball (or 4 cm box) resting on a Hunt-Crossley table (3e4 N/m), free or on three slide joints."""
    import mujoco

    ms = mujoco.MjSpec()
    ms.option.timestep = 0.001
    ms.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    ms.option.cone, ms.option.impratio = mujoco.mjtCone.mjCONE_ELLIPTIC, IMPRATIO  # as build_spec sets them
    ms.option.gravity = [0.0, 0.0, -9.81 if gravity else 0.0]
    body = ms.worldbody.add_body()
    body.pos = [0.5, 0.0, 0.5 + 0.02 - 1e-7]
    if translate_only:
        for axis in ([1, 0, 0], [0, 1, 0], [0, 0, 1]):
            j = body.add_joint()
            j.type, j.axis = mujoco.mjtJoint.mjJNT_SLIDE, axis
    else:
        body.add_freejoint()
    g = body.add_geom()
    g.name, g.mass = "ball", MASS_KG
    g.type = mujoco.mjtGeom.mjGEOM_BOX if box else mujoco.mjtGeom.mjGEOM_SPHERE
    g.size = [0.02] * 3 if box else [0.02, 0, 0]
    g.contype, g.conaffinity = ARM_CONTYPE, ARM_CONAFFINITY
    scene = parse_scene({"obstacles": [{"kind": "table", "top_m": 0.5, "lateral_friction": mu,
                                        "contact_stiffness_n_m": K_N_M, "contact_dissipation_s_m": alpha_s_m}]})
    names = add_obstacles(ms, scene, np.eye(3), np.zeros(3), ContactModel(0.002), arm_inverse_masses(ms.compile()))
    m = ms.compile()
    return m, mujoco.MjData(m), surface_contact_law(m, scene.all_obstacles(), names, m.opt.timestep)


def _step(m, d, law):
    import mujoco

    mujoco.mj_step1(m, d)
    law.apply(d)
    mujoco.mj_step2(m, d)


def _hunt_crossley_restitution(alpha_s_m: float, v_in_m_s: float) -> float:
    """The law's restitution, independently of any simulation: ``m v dv / dx = -K x (1 + alpha v)`` gives, over a
    contact from x = 0 back to x = 0, ``u_in - ln(1 + u_in) = -u_out - ln(1 - u_out)`` with ``u = alpha v``
    (Marhefka and Orin 1999, whatever K and m); ``e = u_out / u_in``."""
    u_in = alpha_s_m * v_in_m_s
    lhs = u_in - math.log1p(u_in)
    # in w = -ln(1 - u_out): w - 1 + exp(-w) = lhs, bracketed by 0 and lhs + 1
    w = brentq(lambda w: w - 1.0 + math.exp(-w) - lhs, 0.0, lhs + 1.0)
    return -math.expm1(-w) / u_in


@pytest.mark.parametrize("alpha_s_m,v_in_m_s", [(100.0, 0.03), (667.0, 0.03), (667.0, 0.1)])
def test_a_ball_comes_back_at_the_laws_restitution(alpha_s_m, v_in_m_s):
    """Without gravity, a 2 kg ball meets the surface at ``v_in`` and leaves at the restitution of the law's energy
    balance (0.31, 0.050, 0.015 here) within 3 %. Every step in contact, MuJoCo's normal force is the law at the
    step's penetration and the rate at its end, ``K x (1 + alpha dx/dt_next)`` (the implicit damper), within
    1e-6 N, and never a pull."""
    import mujoco

    m, d, law = _ball(alpha_s_m, gravity=False)
    d.qpos[2] += 1e-6  # 1 um above: the first step is free
    d.qvel[2] = -v_in_m_s
    f6, forces, law_n, v_out = np.zeros(6), [], [], 0.0
    for _ in range(600):
        _step(m, d, law)
        if d.ncon:
            mujoco.mj_contactForce(m, d, 0, f6)
            forces.append(f6[0])
            x = -d.contact[0].dist  # the step's penetration (found in mj_step1)
            law_n.append(max(0.0, K_N_M * x * (1.0 - alpha_s_m * d.qvel[2])))
        v_out = max(v_out, d.qvel[2])
    forces = np.array(forces)
    assert forces.size > 3 and forces.min() >= 0.0
    assert np.abs(forces - np.array(law_n)).max() < 1e-6
    assert v_out / v_in_m_s == pytest.approx(_hunt_crossley_restitution(alpha_s_m, v_in_m_s), rel=0.03)


def test_a_ball_rests_on_it_at_its_weight_over_the_stiffness():
    """With gravity the ball settles at ``m g / K`` (within 1 %) and the contact force is ``m g``: at rest the law
    is the spring alone. It sinks in like a viscous surface, with the time constant ``alpha x`` = 0.44 s at that
    depth, so 4 s (9 time constants)."""
    import mujoco

    m, d, law = _ball(667.0, gravity=True)
    for _ in range(4000):
        _step(m, d, law)
        assert d.ncon == 1
    f6 = np.zeros(6)
    mujoco.mj_contactForce(m, d, 0, f6)
    assert -d.contact[0].dist == pytest.approx(MASS_KG * 9.81 / K_N_M, rel=0.01)
    assert f6[0] == pytest.approx(MASS_KG * 9.81, rel=1e-3)


@pytest.mark.parametrize("slip_m_s", [0.01, 0.067])
def test_a_sliding_ball_is_held_at_its_weight_over_the_stiffness(slip_m_s):
    """A 2 kg ball on slide joints dragged along the 667 s/m surface at the Panda's hand speeds (1 and 6.7 cm/s)
    sits at ``m g / K`` within 1 % and is held by ``m g``: MuJoCo's sliding zone adds ``D0 mu_f |aref_t|`` to the
    normal force, and the friction rows' scaling with the normal's ``D`` keeps that at MuJoCo's own small
    ``D0`` (without it 17.5 of the 19.6 N at 6.7 cm/s on 250 s/m, at a tenth of the depth)."""
    import mujoco

    m, d, law = _ball(667.0, gravity=True, translate_only=True)
    for _ in range(3000):
        _step(m, d, law)
    f6, depth, normal = np.zeros(6), [], []
    for k in range(2000):
        d.qfrc_applied[0] = 2000.0 * (slip_m_s - d.qvel[0]) + 0.5 * MASS_KG * 9.81  # a speed servo along x
        _step(m, d, law)
        if k >= 1000:
            assert d.ncon == 1
            mujoco.mj_contactForce(m, d, 0, f6)
            depth.append(-d.contact[0].dist)
            normal.append(f6[0])
    assert d.qvel[0] == pytest.approx(slip_m_s, rel=0.02)  # sliding
    assert np.mean(depth) == pytest.approx(MASS_KG * 9.81 / K_N_M, rel=0.01)
    assert np.mean(normal) == pytest.approx(MASS_KG * 9.81, rel=1e-3)


@pytest.mark.parametrize("push_over_mu_mg,holds", [(0.6, True), (1.2, False)])
def test_friction_on_the_hunt_crossley_table_is_coulombs(push_over_mu_mg, holds):
    """The 2 kg box pushed sideways for 1 s on the 667 s/m surface: below mu m g it stays (creep under 2 mm/s),
    above it slides off at (F - mu m g) / m within 10 %: the friction rows scaled with the normal's ``D`` keep
    MuJoCo's friction cone (scaled 1000 x more, the box did not slide at 1.2 mu m g)."""
    mu = 0.5
    m, d, law = _ball(667.0, gravity=True, box=True, mu=mu)
    for _ in range(1500):
        _step(m, d, law)
    assert d.ncon == 4
    d.xfrc_applied[1, 0] = push_over_mu_mg * mu * MASS_KG * 9.81
    x0 = d.qpos[0]
    for _ in range(500):
        _step(m, d, law)
    x_half = d.qpos[0]
    for _ in range(500):
        _step(m, d, law)
    if holds:
        assert abs(d.qpos[0] - x_half) / 0.5 < 2e-3  # m/s, creep
    else:  # sliding: (F - mu m g) / m = 0.2 mu g, over 1 s about 0.5 m
        assert d.qpos[0] - x0 == pytest.approx(0.5 * 0.2 * mu * 9.81, rel=0.1)
