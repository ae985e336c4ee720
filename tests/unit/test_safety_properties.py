"""Property tests: whatever the inputs (NaN, Inf, huge values, jumps), the outputs stay in the envelope."""

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from exoframe.profile import new_profile
from exoframe.safety.master_envelope import MasterEnvelope
from exoframe.safety.slave_filter import SlaveMotionFilter

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")

DT = 0.001
wild = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64),
                 st.floats(min_value=-1e300, max_value=1e300),
                 st.floats(min_value=-5.0, max_value=5.0))
vec7 = st.lists(wild, min_size=7, max_size=7)
ENV = MasterEnvelope(new_profile("prop"), DT)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(vec7, vec7, vec7), min_size=1, max_size=40))
def test_master_torque_never_leaves_the_envelope(seq):
    env = ENV
    env.reset()
    out = np.zeros(7)
    vmax = math.radians(120.0)
    for q, dq, tau in seq:
        q, dq, tau = np.array(q), np.array(dq), np.array(tau)
        env.apply(q, dq, tau, out)
        assert np.all(np.isfinite(out))
        assert np.all(np.abs(out) <= env.tau_max_nm)
        fast = np.isfinite(dq) & (np.abs(dq) > vmax)
        if np.all(np.isfinite(dq)) and np.all(np.isfinite(q)):
            # above the speed limit the exoskeleton only removes energy
            assert np.all(out[fast] * dq[fast] <= 0.0)
        env.safe_torque(dq, tau, out, gravity_comp=True)
        assert np.all(np.isfinite(out)) and np.all(np.abs(out) <= env.tau_max_nm)


Q_MIN = np.array([-2.8, -1.7, -2.8, -3.0, -2.8, -0.0, -2.8])
Q_MAX = np.array([2.8, 1.7, 2.8, -0.1, 2.8, 3.7, 2.8])
VMAX, AMAX, JMAX = np.array([2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0]), 3.6, 60.0


def check_limits(qs, q0):
    q = np.vstack([q0, q0, q0, qs])
    v = np.diff(q, axis=0) / DT
    a = np.diff(v, axis=0) / DT
    j = np.diff(a, axis=0) / DT
    assert np.all(np.isfinite(qs))
    assert np.all(qs >= Q_MIN - 1e-6) and np.all(qs <= Q_MAX + 1e-6)
    assert np.abs(v).max() <= VMAX.max() * (1 + 1e-6) + 1e-9
    assert np.abs(a).max() <= AMAX * (1 + 1e-5) + 1e-6
    assert np.abs(j).max() <= JMAX * (1 + 1e-4) + 1e-3


request = st.one_of(vec7, st.lists(st.floats(min_value=-4, max_value=4), min_size=7, max_size=7))
# each entry: a request held for a number of ticks (so jumps and holds both occur)
program = st.lists(st.tuples(request, st.integers(min_value=1, max_value=120)), min_size=1, max_size=12)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(program)
def test_slave_targets_within_joint_velocity_acceleration_jerk_limits(prog):
    f = SlaveMotionFilter(7, Q_MIN, Q_MAX, VMAX, AMAX, JMAX, DT)
    q0 = (Q_MIN + Q_MAX) / 2
    f.reset(q0)
    qo, dqo, qs = np.zeros(7), np.zeros(7), []
    for r, k in prog:
        r = np.array(r)
        for _ in range(k):
            f.apply(r, qo, dqo)
            qs.append(qo.copy())
            assert np.all(np.abs(dqo) <= VMAX * (1 + 1e-9))
    check_limits(np.array(qs), q0)


@pytest.fixture(scope="module")
def panda_kin():
    pytest.importorskip("pinocchio")
    import pybullet_data

    from exoframe.kinematics.arm_model import ArmModel
    from exoframe.safety.slave_kinematics import EEKinematics

    names = [f"panda_joint{i}" for i in range(1, 8)]
    arm = ArmModel.from_urdf(os.path.join(pybullet_data.getDataPath(), "franka_panda/panda.urdf"), names,
                             "panda_grasptarget", "panda_link0",
                             locked_q={"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02})
    return arm, EEKinematics(arm)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(st.lists(st.floats(min_value=-1.0, max_value=1.0), min_size=7, max_size=7),
                          st.integers(min_value=50, max_value=400)), min_size=1, max_size=5))
def test_slave_cartesian_speed_never_above_200_mm_s(panda_kin, prog):
    arm, kin = panda_kin
    lo, hi = arm.q_min_rad + 0.035, arm.q_max_rad - 0.035
    q0 = np.array([0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4])
    f = SlaveMotionFilter(7, lo, hi, 2.0, AMAX, JMAX, DT, kinematics=kin,
                          workspace_min_m=[0.1, -0.5, 0.05], workspace_max_m=[0.8, 0.5, 0.9])
    f.reset(q0)
    qo, dqo = np.zeros(7), np.zeros(7)
    p_prev = arm.fk(q0)[0]
    worst = 0.0
    for d, k in prog:
        r = q0 + np.array(d)  # jumps of up to 1 rad per joint
        for _ in range(k):
            f.apply(r, qo, dqo)
            p = arm.fk(qo)[0]  # position from pinocchio FK (not the filter's Jacobian)
            worst = max(worst, float(np.linalg.norm(p - p_prev)) / DT)
            p_prev = p
    assert worst <= 0.2 + 1e-4
