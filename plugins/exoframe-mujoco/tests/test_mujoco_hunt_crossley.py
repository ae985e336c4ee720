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


def _ball(alpha_s_m: float, gravity: bool):
    import mujoco

    ms = mujoco.MjSpec()
    ms.option.timestep = 0.001
    ms.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    ms.option.cone, ms.option.impratio = mujoco.mjtCone.mjCONE_ELLIPTIC, IMPRATIO  # as build_spec sets them
    ms.option.gravity = [0.0, 0.0, -9.81 if gravity else 0.0]
    body = ms.worldbody.add_body()
    body.pos = [0.5, 0.0, 0.5 + 0.02 - 1e-7]
    body.add_freejoint()
    g = body.add_geom()
    g.name, g.mass, g.type, g.size = "ball", MASS_KG, mujoco.mjtGeom.mjGEOM_SPHERE, [0.02, 0, 0]
    g.contype, g.conaffinity = ARM_CONTYPE, ARM_CONAFFINITY
    scene = parse_scene({"obstacles": [{"kind": "table", "top_m": 0.5, "contact_stiffness_n_m": K_N_M,
                                        "contact_dissipation_s_m": alpha_s_m}]})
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
