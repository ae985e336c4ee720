"""The pybullet slave's impedance mode (the shared drive of exoframe.slave_control on pybullet's own Jacobian
and inverse dynamics): the slave kit and the impedance kit (closed-form statics against a known push and a
rigid wall, the torque limits) on every arm, and its bench entry."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from exoframe.testing import check_impedance_slave, check_slave
from exoframe_pybullet.slave import PybulletSlave

ROBOTS = ["panda", "kuka_iiwa", "xarm"]


def _factory(robot, **impedance):
    cfg = {"robot": robot, "control_mode": "impedance", **({"impedance": impedance} if impedance else {})}
    return lambda ctx: PybulletSlave(PybulletSlave.Config(**cfg), ctx)


def push_at_hand(slave: PybulletSlave, force_n: np.ndarray) -> None:
    """``force_n`` (base frame = world: the arms stand at the origin) at the end-effector link's origin, for
    the next step (pybullet clears external forces after each ``stepSimulation``)."""
    if not force_n.any():
        return
    c, b, link = slave.client_id, slave.body_id, slave.impedance_drive.ee_link
    at = p.getLinkState(b, link, computeForwardKinematics=1, physicsClientId=c)[4]
    p.applyExternalForce(b, link, force_n.tolist(), at, p.WORLD_FRAME, physicsClientId=c)


@pytest.mark.parametrize("robot", ROBOTS)
def test_conformance_impedance_mode(robot):
    """The kit's joint-space move: a compliant Cartesian impedance (Franka's example gains: the wrist's
    rotation is overdamped, D/K = 0.6 s) reaches joint targets only through the task and a null-space
    posture, so a stiffer posture (20 N m/rad, inside Franka's example range 0-100) and 2 s to settle."""
    out = check_slave(_factory(robot, nullspace_stiffness_nm_rad=20.0), settle_steps=1000)
    assert out["model_error_m"] < 1e-6


@pytest.mark.parametrize("robot", ROBOTS)
def test_impedance_kit(robot):
    """A 10 N push settles at F / K, the torque limits hold on a joint step, a wall balances K x penetration."""
    out = check_impedance_slave(_factory(robot), push_at_hand)
    assert out["push_displacement_m"][0] == pytest.approx(out["push_expected_m"], rel=0.05)
    assert out["wall_force_n"] == pytest.approx(-out["wall_spring_n"], rel=0.05)


def test_the_bench_entry_reports_each_mode_through_the_hook():
    from exoframe.hooks import plugin_manager

    impls = [i for i in plugin_manager().hook.exoframe_benchmarks.get_hookimpls() if i.plugin_name == "pybullet"]
    assert len(impls) == 1
    run = dict(impls[0].function())["pybullet"]
    out = run(20)
    assert set(out) == {"position", "torque", "impedance"}
    imp = out["impedance"]
    assert imp["impedance_law"]["n"] == imp["torque_compute"]["n"] == imp["tick"]["n"] == 20
    # the law is one part of the torque computation, which is one part of the tick
    assert 0 < imp["impedance_law"]["p50_us"] < imp["torque_compute"]["p50_us"] < imp["tick"]["p50_us"]
