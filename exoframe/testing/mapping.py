"""The mapping kit: :func:`check_mapping` (and :func:`check_engage`, its no-jump-at-engage part)."""

from __future__ import annotations

from typing import Callable

import numpy as np

from exoframe.kinds.mapping import Mapping, MappingContext, MappingResult
from exoframe.kinds.slave import SlaveContext, SlaveRobot, SlaveState
from exoframe.messages import MasterSample
from exoframe.testing.contract import (
    arrays_of,
    check_array,
    check_config_class,
    check_finite,
    check_in_place,
    default_profile,
    fail,
    growth_per_call,
)

#: the arrays of a MappingResult
RESULT_ARRAYS = ("q_rad", "dq_rad_s", "target_pos_m", "target_quat_xyzw")


def check_engage(mapping: Mapping, sample, slave_state, n_ticks: int = 5) -> dict:
    """Check a constructed mapping: ``reset`` then ``map`` of the same sample targets the slave's current
    pose (no jump at engage), and the result is finite. Returns the jump in rad and the residual in m."""
    name = type(mapping).__name__
    n = len(slave_state.q_rad)
    res = MappingResult(n)
    mapping.reset(sample, slave_state)
    jump = 0.0
    for _ in range(n_ticks):
        mapping.map(sample, slave_state, res)
        if not (np.isfinite(res.q_rad).all() and np.isfinite(res.target_pos_m).all()):
            fail(name, f"map(): non-finite result {res.q_rad}")
        jump = max(jump, float(np.abs(res.q_rad - slave_state.q_rad).max()))
    if jump > 1e-3:
        fail(name, f"map() right after reset() moved the target {jump:.4g} rad away from the slave's joints")
    return {"jump_rad": jump, "residual_m": res.residual_m}


def operator_sample(profile=None) -> MasterSample:
    """A :class:`~exoframe.messages.MasterSample` of the operator's exo at its home posture: joints, handle
    position (m) and orientation in the exo base frame, arm lengths (m)."""
    from exoframe.exo.model import ExoModel

    profile = default_profile(profile)
    exo = ExoModel(profile.arm.upper_arm_mm, profile.arm.forearm_mm)
    exo.update(exo.home_q_rad)
    smp = MasterSample()
    smp.q_rad[:] = exo.home_q_rad
    smp.ee_pos_m[:] = exo.ee_pos_m
    smp.ee_quat_xyzw[:] = exo.ee_quat_xyzw
    smp.arm_lengths_m[:] = (profile.arm.upper_arm_mm * 1e-3, profile.arm.forearm_mm * 1e-3)
    return smp


def check_mapping(factory: Callable[[MappingContext], Mapping] | Mapping,
                  slave_factory: Callable[[SlaveContext], SlaveRobot] | MasterSample, *engage_args,
                  profile=None, dt_s: float = 0.002, scale: float = 1.0, move_m: float = 0.01,
                  move_rad: float = 0.02, settle_ticks: int = 250, tol_m: float = 2e-3, alloc_calls: int = 200) -> dict:
    """Check a mapping against the :class:`~exoframe.kinds.mapping.Mapping` contract on a real slave.

    ``factory(context)`` returns a new mapping for a :class:`~exoframe.kinds.mapping.MappingContext` (the
    started slave from ``slave_factory(SlaveContext)``, ``scale``, ``dt_s``, ``profile``). The check validates
    ``R_ms`` (a rotation), engages (``reset`` then ``map`` of the operator's home sample: no jump), then moves
    the sample a little (``move_m`` along the handle's position, ``move_rad`` on every joint) and for
    ``settle_ticks`` ticks maps, commands the slave and steps it: every result finite and written in place,
    and at the end the slave's end-effector (its own forward kinematics, read back) within ``tol_m`` of the
    mapping's target. Then checks that ``map`` keeps no memory per call. Returns what it measured.

    Called as ``check_mapping(mapping, sample, slave_state[, n_ticks])`` (a constructed mapping first) it runs
    :func:`check_engage` only, as earlier versions did.
    """
    if isinstance(factory, Mapping):  # the earlier form: check_mapping(mapping, sample, slave_state[, n_ticks])
        return check_engage(factory, slave_factory, *engage_args)
    profile = default_profile(profile)
    slave = slave_factory(SlaveContext(dt_s=dt_s))
    if not isinstance(slave, SlaveRobot):
        fail(type(slave).__name__, "slave_factory must return a SlaveRobot")
    slave.start()
    try:
        return _check_on(factory, slave, profile, dt_s, scale, move_m, move_rad, settle_ticks, tol_m, alloc_calls)
    finally:
        slave.close()


def _check_on(factory, slave, profile, dt_s, scale, move_m, move_rad, settle_ticks, tol_m, alloc_calls) -> dict:
    m = factory(MappingContext(slave=slave, scale=scale, dt_s=dt_s, profile=profile))
    name = type(m).__name__
    if not isinstance(m, Mapping):
        fail(name, "factory must return a Mapping")
    check_config_class(type(m), name)
    r = m.R_ms
    check_array(name, "R_ms", r, (3, 3))
    if not (np.allclose(r @ r.T, np.eye(3), atol=1e-9) and np.linalg.det(r) > 0):
        fail(name, f"R_ms must be a rotation matrix (orthonormal, det +1), got {r.tolist()}")
    n = slave.n_dof
    st = SlaveState(n)
    slave.read(st)
    smp = operator_sample(profile)
    out = {"n_dof": n}
    out.update(check_engage(m, smp, st))
    res = MappingResult(n)
    before = arrays_of(res, RESULT_ARRAYS)
    m.reset(smp, st)
    # a small motion of the operator: the handle along a diagonal, every joint a little
    smp.ee_pos_m[:] += move_m * np.array([1.0, -1.0, 1.0]) / np.sqrt(3.0)
    smp.q_rad[:] += move_rad
    for _ in range(settle_ticks):
        m.map(smp, st, res)
        check_in_place(name, "map()", res, before)
        _check_result(name, res, n)
        slave.command(res.q_rad, res.dq_rad_s)
        slave.step()
        slave.read(st)
    err = float(np.linalg.norm(st.ee_pos_m - res.target_pos_m))
    out["tracking_error_m"] = err
    out["residual_m"] = float(res.residual_m)
    if err > tol_m:
        fail(name, f"after a {move_m} m / {move_rad} rad move of the operator and {settle_ticks} ticks, the "
                   f"slave's end-effector {st.ee_pos_m.tolist()} is {err:.4f} m from the mapping's target "
                   f"{res.target_pos_m.tolist()} (allowed {tol_m} m): map() does not drive the slave's "
                   f"forward kinematics to its target")
    out.update(growth_per_call(name, lambda: m.map(smp, st, res), "map()", alloc_calls))
    return out


def _check_result(name: str, res: MappingResult, n: int) -> None:
    check_array(name, "map(): MappingResult.q_rad", res.q_rad, (n,))
    check_array(name, "map(): MappingResult.dq_rad_s", res.dq_rad_s, (n,))
    check_array(name, "map(): MappingResult.target_pos_m", res.target_pos_m, (3,))
    check_array(name, "map(): MappingResult.target_quat_xyzw", res.target_quat_xyzw, (4,))
    for field in RESULT_ARRAYS:
        check_finite(name, f"map(): MappingResult.{field}", getattr(res, field))
    qn = float(np.linalg.norm(res.target_quat_xyzw))
    if abs(qn - 1.0) > 1e-6:
        fail(name, f"map(): MappingResult.target_quat_xyzw has norm {qn}, must be 1")


def figure_eight_errors_m(slave: SlaveRobot, ticks: int = 1000, dt_s: float = 0.002, width_m: float = 0.1,
                          freq_hz: float = 0.5) -> np.ndarray:
    """Drive a started ``slave`` through the built-in ``scaled-pose`` mapping (scale 1) along a figure-eight of
    the hand in the y-z plane (``width_m`` wide, ``freq_hz``, from the slave's pose at the call), one
    ``command`` / ``step`` / ``read`` per tick of ``dt_s`` s; returns the per-tick distance between the slave's
    end-effector and the mapping's target (``ticks``,), m. The caller asserts on it and closes the slave."""
    from exoframe.builtin.scaled_pose import ScaledPoseMapping
    from exoframe.exo.figure_eight import FigureEight

    st = SlaveState(slave.n_dof)
    slave.read(st)
    m = ScaledPoseMapping(ScaledPoseMapping.Config(), MappingContext(slave=slave, scale=1.0, dt_s=dt_s))
    fe = FigureEight(np.zeros(3), width_m, freq_hz, "yz", 0.5)
    smp = MasterSample()
    pos, vel = np.zeros(3), np.zeros(3)
    m.reset(smp, st)
    res = MappingResult(slave.n_dof)
    err = np.empty(int(ticks))
    for k in range(err.size):
        fe.sample(k * dt_s, pos, vel)
        smp.ee_pos_m[:] = pos
        m.map(smp, st, res)
        slave.command(res.q_rad, res.dq_rad_s)
        slave.step()
        slave.read(st)
        err[k] = np.linalg.norm(st.ee_pos_m - res.target_pos_m)
    return err
