"""Slave QP safety filter + Ruckig, on a real pinocchio Panda model, checked with pybullet's kinematics."""

import math
import os

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
pybullet = pytest.importorskip("pybullet")
import pybullet_data  # noqa: E402

from exoframe.kinematics.arm_model import ArmModel  # noqa: E402
from exoframe.safety import slave_filter as SF  # noqa: E402
from exoframe.safety.slave_filter import SlaveMotionFilter  # noqa: E402
from exoframe.safety.slave_kinematics import EEKinematics  # noqa: E402

DT = 0.001
URDF = os.path.join(pybullet_data.getDataPath(), "franka_panda/panda.urdf")
NAMES = [f"panda_joint{i}" for i in range(1, 8)]
Q0 = np.array([0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4])
VMAX, AMAX, JMAX = 2.0, 3.6, 60.0


@pytest.fixture(scope="module")
def arm():
    return ArmModel.from_urdf(URDF, NAMES, "panda_grasptarget", "panda_link0",
                              locked_q={"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02})


@pytest.fixture(scope="module")
def bullet():
    cid = pybullet.connect(pybullet.DIRECT)
    body = pybullet.loadURDF(URDF, useFixedBase=True, physicsClientId=cid)
    idx = {pybullet.getJointInfo(body, j, physicsClientId=cid)[1].decode(): j
           for j in range(pybullet.getNumJoints(body, physicsClientId=cid))}
    links = {pybullet.getJointInfo(body, j, physicsClientId=cid)[12].decode(): j
             for j in range(pybullet.getNumJoints(body, physicsClientId=cid))}
    yield cid, body, idx, links
    pybullet.disconnect(cid)


def bullet_fk(bullet, q, fingers=0.02):
    cid, body, idx, links = bullet
    for name, v in zip(NAMES, q):
        pybullet.resetJointState(body, idx[name], float(v), physicsClientId=cid)
    for f in ("panda_finger_joint1", "panda_finger_joint2"):
        pybullet.resetJointState(body, idx[f], fingers, physicsClientId=cid)
    st = pybullet.getLinkState(body, links["panda_grasptarget"], computeForwardKinematics=True, physicsClientId=cid)
    return np.array(st[4])


def make(arm, **kw):
    f = SlaveMotionFilter(7, arm.q_min_rad + 0.03, arm.q_max_rad - 0.03, VMAX, AMAX, JMAX, DT,
                          kinematics=EEKinematics(arm), **kw)
    f.reset(Q0)
    return f


def run(f, requests):
    qo, dqo = np.zeros(7), np.zeros(7)
    qs = []
    for r in requests:
        f.apply(np.asarray(r, dtype=float), qo, dqo)
        qs.append(qo.copy())
    return np.array(qs)


def derivatives(qs, q_start):
    q = np.vstack([q_start, q_start, q_start, qs])  # at rest before the first tick
    v = np.diff(q, axis=0) / DT
    a = np.diff(v, axis=0) / DT
    j = np.diff(a, axis=0) / DT
    return v, a, j


def test_jacobian_matches_pybullet(arm, bullet):
    cid, body, idx, links = bullet
    kin = EEKinematics(arm)
    J, p = np.zeros((3, 7)), np.zeros(3)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = rng.uniform(arm.q_min_rad, arm.q_max_rad)
        kin(q, J, p)
        assert np.allclose(p, bullet_fk(bullet, q), atol=1e-6)
        # pybullet's Jacobian of the same point (all movable joints incl. fingers)
        qa = [pybullet.getJointState(body, j, physicsClientId=cid)[0] for j in range(pybullet.getNumJoints(body))
              if pybullet.getJointInfo(body, j)[2] != pybullet.JOINT_FIXED]
        jl, _ = pybullet.calculateJacobian(body, links["panda_grasptarget"], [0, 0, 0], qa, [0.0] * len(qa),
                                           [0.0] * len(qa), physicsClientId=cid)
        assert np.allclose(J, np.array(jl)[:, :7], atol=1e-6)


def test_master_jump_becomes_a_jerk_limited_move_under_200_mm_s(arm, bullet):
    f = make(arm)
    target = Q0 + np.array([0.6, 0.4, -0.5, 0.5, 0.6, -0.4, 0.5])  # an instantaneous jump of the request
    qs = run(f, [target] * 4000)
    v, a, j = derivatives(qs, Q0)
    assert np.abs(v).max() <= VMAX + 1e-6
    assert np.abs(a).max() <= AMAX * (1 + 1e-6)
    assert np.abs(j).max() <= JMAX * (1 + 1e-5)
    # Cartesian speed from pybullet's forward kinematics (independent of pinocchio)
    p = np.array([bullet_fk(bullet, q) for q in qs[::5]])
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / (5 * DT)
    assert speed.max() <= 0.2 + 1e-4
    assert speed.max() > 0.15  # the limit, not something slower, governed the motion
    assert np.abs(qs[-1] - target).max() < 1e-3  # and it still gets there


def test_slows_before_workspace_face_and_stays_inside(arm, bullet):
    kin = EEKinematics(arm)
    J, p0 = np.zeros((3, 7)), np.zeros(3)
    kin(Q0, J, p0)
    x_face = p0[0] + 0.06
    f = make(arm, workspace_min_m=[-1, -1, -1], workspace_max_m=[x_face, 1, 1], barrier_gain_per_s=5.0)
    # ask for a point 0.15 m past the face along +x (joint request from a pseudo-inverse walk)
    q, reqs = Q0.copy(), []
    for _ in range(1500):
        kin(q, J, p0)
        q = q + np.linalg.pinv(J) @ np.array([0.15 / 1500 * 1.5, 0, 0]) if p0[0] < x_face + 0.15 else q
        reqs.append(q.copy())
    qs = run(f, reqs + [reqs[-1]] * 1500)
    x = np.array([bullet_fk(bullet, qq)[0] for qq in qs[::10]])
    assert x.max() <= x_face + 2e-3
    vx = np.diff(x) / (10 * DT)
    near = np.abs(x[1:] - x_face) < 0.005
    far = (x_face - x[1:]) > 0.04
    assert near.any() and far.any()
    assert vx[near].max() < 0.5 * vx[far].max()  # it slowed down before the face


def test_joint_limits_respected_with_braking(arm):
    f = make(arm)
    lo, hi = arm.q_min_rad + 0.03, arm.q_max_rad - 0.03
    # joint 7 turns the flange about the axis the grasp point lies on: no Cartesian speed limit on it
    far = Q0.copy()
    far[6] = -10.0  # beyond its lower limit
    qs = run(f, [far] * 3000)
    assert np.all(qs >= lo - 1e-6) and np.all(qs <= hi + 1e-6)
    assert qs[-1, 6] == pytest.approx(lo[6], abs=1e-3)  # it arrives at the limit ...
    v6 = np.diff(qs[:, 6]) / DT
    assert np.abs(v6).max() == pytest.approx(VMAX, rel=1e-3)  # ... at full speed while far from it
    v, a, j = derivatives(qs, Q0)
    assert np.abs(a).max() <= AMAX * (1 + 1e-6) and np.abs(j).max() <= JMAX * (1 + 1e-5)


def test_nonfinite_request_brakes_smoothly(arm):
    f = make(arm)
    tgt = Q0 + 0.3
    qs1 = run(f, [tgt] * 300)
    bad = np.full(7, np.nan)
    qo, dqo = np.zeros(7), np.zeros(7)
    st = f.apply(bad, qo, dqo)
    assert st & SF.NONFINITE_REQUEST and np.all(np.isfinite(qo))
    qs2 = run(f, [bad] * 800)
    qs = np.vstack([qs1, qo, qs2])
    v, a, j = derivatives(qs, Q0)
    assert np.abs(j).max() <= JMAX * (1 + 1e-5)
    assert np.abs(v[-1]).max() < 1e-6  # it came to rest


def test_tracks_a_slow_motion(arm):
    f = make(arm)
    t = np.arange(3000) * DT
    reqs = Q0 + 0.1 * np.sin(2 * math.pi * 0.5 * t)[:, None] * np.array([1, 0.5, 0, 0.5, 0, 0.5, 0])
    qs = run(f, reqs)
    assert np.abs(qs[1000:] - reqs[1000:]).max() < 0.01  # rad, after the start-up transient


@pytest.mark.filterwarnings("ignore")
def test_daqp_solution_matches_osqp_through_qpsolvers(arm):
    import qpsolvers

    fa = make(arm, backend="daqp")
    rng = np.random.default_rng(3)
    qo, dqo = np.zeros(7), np.zeros(7)
    n = 7
    for _ in range(20):
        r = Q0 + rng.normal(scale=0.3, size=7)
        fa.apply(r, qo, dqo)
        va = np.zeros(7)
        assert fa._solve(va) is not None
        A, bu, bl = fa._A, fa._bu, fa._bl
        vb = qpsolvers.solve_qp(np.eye(n), fa._f, np.vstack([A, -A]), np.concatenate([bu[n:], -bl[n:]]),
                                lb=bl[:n], ub=bu[:n], solver="osqp", eps_abs=1e-9, eps_rel=1e-9,
                                max_iter=200000, polish=True)
        assert np.allclose(va, vb, atol=1e-5)


def test_bad_backend_and_limits_rejected(arm):
    with pytest.raises(ValueError, match="installed"):
        make(arm, backend="no-such-solver")
    with pytest.raises(ValueError, match="q_min < q_max"):
        SlaveMotionFilter(2, [1, 1], [0, 2], 1, 1, 1, DT)


@pytest.mark.parametrize("compiled_chain", [True, False])
@pytest.mark.parametrize("tilted_base", [False, True])
def test_ee_kinematics_matches_finite_differences_and_fk(tilted_base, compiled_chain):
    """The filter's end-effector Jacobian (built from data.J) against central differences of its own
    position, and the position against the arm model's FK, with an identity and a tilted, offset base."""
    a = ArmModel.from_urdf(URDF, NAMES, "panda_grasptarget", "panda_link0",
                           locked_q={"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02})
    if tilted_base:
        a.base_pose = pin.SE3(pin.exp3(np.array([0.3, -0.2, 0.9])), np.array([0.1, -0.4, 0.25]))
    kin = EEKinematics(a, compiled_chain=compiled_chain)
    assert (kin._chain is not None) == compiled_chain
    rng = np.random.default_rng(4)
    J, p, pp, pm = np.zeros((3, 7)), np.zeros(3), np.zeros(3), np.zeros(3)
    Jd = np.zeros((3, 7))
    for _ in range(10):
        q = Q0 + rng.uniform(-0.5, 0.5, 7)
        kin(q, J, p)
        np.testing.assert_allclose(p, a.fk(q)[0], atol=1e-12)
        h = 1e-6
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = h
            kin(q + dq, Jd, pp)
            kin(q - dq, Jd, pm)
            np.testing.assert_allclose(J[:, i], (pp - pm) / (2 * h), atol=1e-8)


def test_the_reported_solution_is_what_ruckig_was_asked_for_and_it_honours_the_limits(arm):
    """``v_qp`` after each apply: the filter's solution, the target velocity Ruckig received, within the
    joint speed bounds and (J v) within the Cartesian speed cap."""
    f = make(arm)
    qo, dqo = np.zeros(7), np.zeros(7)
    target = Q0 + np.array([0.6, 0.4, -0.5, 0.5, 0.6, -0.4, 0.5])
    kin = EEKinematics(arm)
    J, p = np.zeros((3, 7)), np.zeros(3)
    solutions = []
    for k in range(300):
        q_start = f.q_cmd.copy()
        f.apply(target if k > 5 else Q0, qo, dqo)
        v = f.v_qp.copy()
        solutions.append(v)
        assert f._inp.target_velocity == pytest.approx(v.tolist(), abs=0.0)
        assert np.all(np.abs(v) <= VMAX + 1e-9)
        kin(q_start, J, p)
        assert np.linalg.norm(J @ v) <= f.ee_speed_max_m_s + 1e-6
    assert np.ptp(np.array(solutions), axis=0).max() > 0.1  # it changed from tick to tick
