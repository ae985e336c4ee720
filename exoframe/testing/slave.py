"""The slave robot kit: :func:`check_slave`."""

from __future__ import annotations

import os
from typing import Callable

import numpy as np

from exoframe.kinds.capabilities import ReportsContactNormal, ReportsWrench, has_capability
from exoframe.kinds.slave import SlaveContext, SlaveRobot, SlaveState
from exoframe.testing.contract import check_config_class, fail


def check_slave(factory: Callable[[SlaveContext], SlaveRobot], dt_s: float = 0.002, settle_steps: int = 150,
                move_rad: float = 0.05, check_model: bool = True) -> dict:
    """Check a slave robot against the :class:`~exoframe.kinds.slave.SlaveRobot` contract.

    ``factory(context)`` returns a new, not yet started slave. The check starts it, reads its state,
    commands a small move and a target beyond the joint limits, holds, compares the reported end-effector
    pose with a pinocchio model of ``urdf_path`` (when ``check_model``), and closes it (twice: close must be
    idempotent). A slave declaring :class:`~exoframe.kinds.ReportsContactNormal` must answer
    ``contact_normal_into`` with a bool, and a finite unit normal when True. Returns the measured numbers
    (``move_error_rad``, ``hold_drift_rad``, ``model_error_m``).
    """
    ctx = SlaveContext(dt_s=dt_s)
    slave = factory(ctx)
    name = type(slave).__name__
    if not isinstance(slave, SlaveRobot):
        fail(name, "factory must return a SlaveRobot")
    check_config_class(type(slave), name)
    n = slave.n_dof
    if n < 1 or len(set(slave.joint_names)) != n or not all(isinstance(j, str) for j in slave.joint_names):
        fail(name, f"joint_names must be n >= 1 unique strings, got {slave.joint_names!r}")
    for attr in ("q_min_rad", "q_max_rad", "dq_max_rad_s"):
        v = np.asarray(getattr(slave, attr))
        if v.shape != (n,) or not np.isfinite(v).all():
            fail(name, f"{attr} must be a finite ({n},) array, got {v!r}")
    lo, hi, vmax = np.asarray(slave.q_min_rad), np.asarray(slave.q_max_rad), np.asarray(slave.dq_max_rad_s)
    if not (lo < hi).all():
        fail(name, f"q_min_rad must be < q_max_rad joint-wise: {lo} vs {hi}")
    if not (vmax > 0).all():
        fail(name, f"dq_max_rad_s must be > 0: {vmax}")
    if not os.path.isfile(str(slave.urdf_path)):
        fail(name, f"urdf_path {slave.urdf_path!r} is not a file")
    if not isinstance(slave.ee_frame, str) or not slave.ee_frame:
        fail(name, "ee_frame must name a URDF frame")
    wrench = isinstance(slave, ReportsWrench) and bool(getattr(slave, "reports_wrench", False))
    normal = has_capability(slave, ReportsContactNormal)
    out: dict = {"n_dof": n, "reports_wrench": wrench, "reports_contact_normal": normal}
    slave.start()
    try:
        st = SlaveState(n)
        slave.read(st)
        _check_state(name, st, lo, hi, wrench)
        if normal:
            _check_contact_normal(name, slave)
        q0 = st.q_rad.copy()
        if check_model:
            from exoframe.kinematics.arm_model import ArmModel

            arm = ArmModel.from_slave(slave)
            p, _ = arm.fk(q0)
            err = float(np.linalg.norm(p - st.ee_pos_m))
            out["model_error_m"] = err
            if err > 1e-3:
                fail(name, f"end-effector position {st.ee_pos_m} differs by {err:.4f} m from the pinocchio model "
                      f"of {slave.urdf_path} ({slave.base_frame!r} -> {slave.ee_frame!r}) at the same joints")
        # a small move inside the limits is followed
        room = np.minimum(hi - q0, q0 - lo)
        sign = np.where(hi - q0 >= q0 - lo, 1.0, -1.0)
        target = q0 + sign * np.minimum(move_rad, 0.5 * room)
        zero = np.zeros(n)
        for _ in range(settle_steps):
            slave.command(target, zero)
            slave.step()
        slave.read(st)
        _check_state(name, st, lo, hi, wrench)
        move_err = float(np.abs(st.q_rad - target).max())
        out["move_error_rad"] = move_err
        if move_err > 0.25 * move_rad + 1e-3:
            fail(name, f"commanded a {move_rad} rad move; after {settle_steps} steps the error is {move_err:.4f} rad")
        # hold keeps the current position
        slave.hold()
        q_hold = st.q_rad.copy()
        for _ in range(settle_steps):
            slave.step()
        slave.read(st)
        drift = float(np.abs(st.q_rad - q_hold).max())
        out["hold_drift_rad"] = drift
        if drift > 0.01:
            fail(name, f"hold(): joints drifted {drift:.4f} rad in {settle_steps} steps")
        # a target beyond the limits never drives a joint past them
        beyond = np.where(sign > 0, hi + 0.5, lo - 0.5)
        for _ in range(settle_steps):
            slave.command(beyond, zero)
            slave.step()
        slave.read(st)
        over = float(max(np.max(st.q_rad - hi), np.max(lo - st.q_rad), 0.0))
        out["limit_violation_rad"] = over
        if over > 0.02:
            fail(name, f"a target beyond the joint limits drove a joint {over:.4f} rad past its limit")
        slave.hold()
    finally:
        slave.close()
    slave.close()
    return out


def _check_contact_normal(name: str, slave) -> None:
    """``contact_normal_into`` in the kit's empty scene: a bool, False (nothing touched) with ``out`` untouched,
    or a finite unit vector."""
    buf = np.full(3, np.pi)
    got = slave.contact_normal_into(buf)
    if not isinstance(got, (bool, np.bool_)):
        fail(name, f"contact_normal_into(): must return a bool, got {got!r}")
    if not got and not np.all(buf == np.pi):
        fail(name, f"contact_normal_into(): returned False but wrote {buf}")
    if got and not (np.isfinite(buf).all() and abs(float(np.linalg.norm(buf)) - 1.0) < 1e-9):
        fail(name, f"contact_normal_into(): returned True with {buf}, which is not a finite unit vector")


def _check_state(name: str, st: SlaveState, lo, hi, wrench: bool) -> None:
    if not (np.isfinite(st.q_rad).all() and np.isfinite(st.dq_rad_s).all()):
        fail(name, f"read(): non-finite joints {st.q_rad} / {st.dq_rad_s}")
    if (st.q_rad < lo - 0.02).any() or (st.q_rad > hi + 0.02).any():
        fail(name, f"read(): joints {st.q_rad} outside limits [{lo}, {hi}]")
    if not np.isfinite(st.ee_pos_m).all():
        fail(name, f"read(): non-finite end-effector position {st.ee_pos_m}")
    qn = float(np.linalg.norm(st.ee_quat_xyzw))
    if abs(qn - 1.0) > 1e-6:
        fail(name, f"read(): end-effector quaternion norm {qn}, must be 1")
    if wrench and not np.isfinite(st.wrench_n).all():
        fail(name, f"read(): declares reports_wrench but wrench_n = {st.wrench_n}")
