"""Benchmarks of the IK and the mappings (``exoframe bench`` calls :func:`bench_mappings`).

All on the profile's slave arm (the demo profile's: the pybullet Panda), loaded through the registry by the
profile's choice, along a 0.1 m, 0.5 Hz figure-eight of the end-effector at 500 Hz, each solve warm-started
from the previous solution (the teleoperation case). Targets: Newton-Raphson IK p99 <= 60 us warm-started;
placo mapping per tick p99 <= 30 us.
"""

from __future__ import annotations

import gc
import time

import numpy as np

from exoframe.bench.replay import DIGEST_KEY, SAMPLES_KEY, digest


def _stats(ns: list[int] | np.ndarray, keep: bool = False) -> dict:
    """p50/p99/max µs of the times ``ns``; ``keep``: also the samples, for a replay minimum over rounds."""
    us = np.asarray(ns, dtype=float) * 1e-3
    out = {"p50_us": float(np.percentile(us, 50)), "p99_us": float(np.percentile(us, 99)),
           "max_us": float(us.max()), "n": int(us.size)}
    if keep:
        out[SAMPLES_KEY] = us
    return out


def profile_slave(profile, dt_s: float = 0.002):
    """The profile's slave robot plugin with its config, made (not started) through the registry.

    The benchmarks need only its arm model (URDF, joints, limits, start pose ``q_start_rad``); the core names
    no slave plugin.
    """
    from exoframe import registry
    from exoframe.kinds.slave import SlaveContext

    choice = profile.plugins.slave
    cls = registry.load_plugin("slaves", choice.name)
    return cls(registry.make_config("slaves", cls, choice.config), SlaveContext(dt_s=dt_s))


def _start_q(slave) -> np.ndarray:
    """The arm's start pose, rad: its own ``q_start_rad`` if it has one, else the middle of its joint range."""
    q0 = getattr(slave, "q_start_rad", None)
    if q0 is None:
        q0 = 0.5 * (np.asarray(slave.q_min_rad, float) + np.asarray(slave.q_max_rad, float))
    return np.array(q0, dtype=float)


def _hand_path(n: int, dt: float = 0.002) -> np.ndarray:
    """(n, 3) figure-eight displacements of the hand, m (0.1 m wide, 0.5 Hz, in the y-z plane)."""
    t = np.arange(n) * dt
    w = np.pi  # 0.5 Hz
    return np.c_[np.zeros(n), 0.05 * np.sin(w * t), 0.025 * np.sin(2 * w * t)]


def bench_newton_ik(slave, n: int = 5000) -> dict:
    """Warm-started damped Newton-Raphson IK alone on ``slave``'s arm (one solve per 500 Hz tick)."""
    from exoframe.kinematics.arm_model import ArmModel
    from exoframe.kinematics.newton import DampedNewtonIK

    arm = ArmModel.from_slave(slave)
    ik = DampedNewtonIK(arm, max_iter=10)
    q = _start_q(slave)
    p0, R0 = arm.fk(q)
    path = p0 + _hand_path(n)
    clock = time.perf_counter_ns
    ts = np.empty(n, dtype=np.int64)
    iters = np.empty(n, dtype=np.int64)
    reached = 0
    gc.disable()
    try:
        for i in range(n):
            t0 = clock()
            reached += ik.solve(path[i], R0, q, q)
            ts[i] = clock() - t0
            iters[i] = ik.iterations
    finally:
        gc.enable()
    out = _stats(ts, keep=True)
    out["reached_fraction"] = reached / n
    out["mean_iterations"] = float(iters.mean())
    out[DIGEST_KEY] = digest(q, iters)  # the same solves in every round: the rounds are replays
    return out


def bench_one_mapping(slave, name: str, n: int = 5000) -> dict:
    """Per-tick ``map()`` time of the installed mapping ``name`` on ``slave``'s arm (an ideal slave follows)."""
    from exoframe import registry
    from exoframe.kinds.mapping import MappingContext, MappingResult
    from exoframe.kinds.slave import SlaveState
    from exoframe.messages import MasterSample

    cls = registry.load_plugin("mappings", name)
    mapping = cls(registry.make_config("mappings", cls, {}), MappingContext(slave=slave, scale=1.0, dt_s=0.002))
    st = SlaveState(slave.n_dof)
    st.q_rad[:] = _start_q(slave)
    smp = MasterSample()
    smp.ee_pos_m[:] = [0.3, 0.0, 0.4]
    path = smp.ee_pos_m.copy() + _hand_path(n)
    q_path = np.outer(np.sin(np.arange(n) * 0.002 * np.pi), np.full(7, 0.2))  # for joint-space mappings
    mapping.reset(smp, st)
    res = MappingResult(slave.n_dof)
    clock = time.perf_counter_ns
    ts = np.empty(n, dtype=np.int64)
    reached = 0
    gc.disable()
    try:
        for i in range(n):
            smp.ee_pos_m[:] = path[i]
            smp.q_rad[:] = q_path[i]
            t0 = clock()
            mapping.map(smp, st, res)
            ts[i] = clock() - t0
            st.q_rad[:] = res.q_rad
            reached += res.reached
    finally:
        gc.enable()
    out = _stats(ts, keep=True)
    out["reached_fraction"] = reached / n
    out[DIGEST_KEY] = digest(res.q_rad, st.q_rad, [reached])
    return out


def bench_pybullet_ik(slave, n: int = 2000) -> dict:
    """Pybullet's calculateInverseKinematics on ``slave``'s URDF and the same target stream, for comparison."""
    import pybullet as p

    from exoframe.experiments.figure8 import PybulletIKReference
    from exoframe.kinematics.arm_model import ArmModel

    arm = ArmModel.from_slave(slave)
    q0 = _start_q(slave)
    p0, R0 = arm.fk(q0)
    quat = p.getQuaternionFromMatrix(R0.flatten().tolist()) if hasattr(p, "getQuaternionFromMatrix") else None
    if quat is None:
        import pinocchio as pin

        quat = pin.Quaternion(R0).coeffs().tolist()
    ref = PybulletIKReference(slave.urdf_path, slave.joint_names, slave.ee_frame, slave.q_min_rad,
                              slave.q_max_rad, q0)
    path = p0 + _hand_path(n)
    us, err = [], []
    try:
        for i in range(n):
            a, e_p, _ = ref.solve(path[i], quat)
            us.append(a)
            err.append(e_p)
    finally:
        ref.close()
    out = _stats(np.asarray(us) * 1e3)
    out["pos_err_max_m"] = float(np.max(err))
    return out


def bench_mappings(n: int = 5000, profile=None) -> dict:
    """Newton IK alone, every installed Cartesian mapping's ``map()``, and pybullet's IK, per 500 Hz tick.

    The arm is ``profile``'s slave robot plugin (:func:`profile_slave`). Returns ``{"p50_us", "p99_us"}`` of
    the scaled-pose mapping at top level, plus ``newton_ik``, ``mappings`` (one entry per installed mapping)
    and ``pybullet_ik`` with p50_us / p99_us / max_us / n.

    Raises:
        ValueError: no profile was given (it chooses the slave arm).
    """
    from exoframe import registry

    if profile is None:
        raise ValueError("the mappings benchmark needs a profile: its slave plugin is the arm")
    n = max(int(n), 200)
    # a fresh arm for each benchmark, so none sees state another left behind
    out: dict = {"newton_ik": bench_newton_ik(profile_slave(profile), n), "mappings": {}}
    for info in registry.list_plugins("mappings"):
        try:
            out["mappings"][info.name] = bench_one_mapping(profile_slave(profile), info.name, n)
        except Exception as err:  # noqa: BLE001 - one broken mapping is reported, not fatal
            out["mappings"][info.name] = {"error": f"{type(err).__name__}: {err}"}
    try:
        out["pybullet_ik"] = bench_pybullet_ik(profile_slave(profile), min(n, 2000))
        ours = out["newton_ik"]["p50_us"]
        out["pybullet_over_newton_p50"] = out["pybullet_ik"]["p50_us"] / ours if ours > 0 else None
    except Exception as err:  # noqa: BLE001
        out["pybullet_ik"] = {"error": f"{type(err).__name__}: {err}"}
    sp = out["mappings"].get("scaled-pose", {})
    out["p50_us"] = sp.get("p50_us")
    out["p99_us"] = sp.get("p99_us")
    return out
