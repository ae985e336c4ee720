"""``bench_passivity(n)``: the passivity layer's per-tick cost (each port's ``apply``), in microseconds.

The master port runs on a station-like torque, gravity and joint-speed set; the slave port on a reference
pressing into a force, with a budget that runs out half-way so the controller's branch is timed too. The
inputs are computed before the timing (the driver does no arithmetic inside it), so each round is the same
work, and two figures are taken:

* per call, wall clock (``master_port``, ``slave_port``, ``both``), beside an empty call of the same shape
  (``baseline``); each keeps its samples and a digest of what the ports computed, so ``exoframe bench
  --repeat N`` gives the ``replay_min`` (each tick's minimum over the identical rounds: the host's share out);
* per tick in the thread's CPU time (``both_cpu``): blocks of :data:`BLOCK` ticks, the layer's block and an
  empty block of the same driver alternating, each timed with ``time.thread_time_ns`` (time the thread was on
  a CPU, so a stolen slice or a busy neighbour does not count); a block's figure is (layer - empty) / BLOCK.
"""

from __future__ import annotations

import time

import numpy as np

from exoframe.bench.feedback import _percentiles
from exoframe.bench.replay import DIGEST_KEY, SAMPLES_KEY, digest
from exoframe.control.passivity import MasterPassivity, SlavePassivity
from exoframe.messages import MasterSample, SlaveReport

DT = 0.002
#: ticks per CPU-time block (thread_time_ns is a system call, ~0.3 us: a block makes it negligible)
BLOCK = 50


def _inputs(n: int):
    """Every tick's (dq (n, 7), tau (n, 7), reference z (n,), budget (n,)) and the gravity torque (7,)."""
    rng = np.random.default_rng(0)
    g = rng.normal(size=7)
    ph = np.arange(n)[:, None] * 1e-3 + np.arange(7)[None, :]
    dq = 0.3 * np.sin(ph)
    tau = g + 2.0 * np.cos(ph)
    z = -1e-5 * np.arange(n)
    budget = np.where(np.arange(n) < n // 2, 0.5e-3, 0.0)
    return dq, tau, z, budget.tolist(), g


def _with_samples(ns: np.ndarray, dig: str) -> dict:
    out = _percentiles(ns)
    out[SAMPLES_KEY] = ns / 1e3
    out[DIGEST_KEY] = dig
    return out


def bench_passivity(n: int = 20000) -> dict:
    """{"master_port", "slave_port", "both", "baseline"}: {p50_us, p99_us, max_us, n} per call over ``n``
    ticks (wall clock), ``both_cpu``: {p50_us, p99_us, max_us, n, block} per tick in thread CPU time, and
    ``contact_rate`` (with the pybullet plugin installed): the opt-in contact-rate removal per call."""
    DQ, TAU, Z, B, g = _inputs(n)
    mp, sp = MasterPassivity(DT), SlavePassivity(DT)
    smp, rep = MasterSample(), SlaveReport()  # the records' own (unaligned) arrays, as the stations pass them
    tau = np.zeros(7)
    dq = smp.dq_rad_s
    ref = smp.ee_pos_m
    rep.wrench_n[:3] = (0.0, 0.0, 20.0)
    force = rep.wrench_n
    m_apply, s_apply = mp.apply, sp.apply
    clock = time.perf_counter_ns
    t_m = np.empty(n, dtype=np.int64)
    t_s = np.empty(n, dtype=np.int64)
    t_b = np.empty(n, dtype=np.int64)

    def empty(*_a) -> None:
        return None

    for k in range(n):
        dq[:] = DQ[k]
        tau[:] = TAU[k]
        ref[2] = Z[k]
        budget = B[k]
        a = clock()
        m_apply(tau, g, dq, budget)
        b = clock()
        s_apply(ref, True, force, 0.5, budget)
        c = clock()
        empty(ref, True, force, 0.5, budget)
        d = clock()
        t_m[k], t_s[k], t_b[k] = b - a, c - b, d - c
    dig = digest(mp.state, sp.state, tau, ref)
    out = {"master_port": _with_samples(t_m, dig), "slave_port": _with_samples(t_s, dig),
           "both": _with_samples(t_m + t_s, dig), "baseline": _with_samples(t_b, dig)}
    out["both_cpu"] = _cpu_per_tick(n, DQ, TAU, Z, B, g)
    cr = _contact_rate(n, DQ)
    if cr is not None:
        out["contact_rate"] = cr
    return out


def _contact_rate(n: int, DQ) -> dict | None:
    """The contact-rate removal along a stated normal (:class:`~exoframe.control.contact_rate.ContactRate`, one
    call per tick in contact) per call, wall clock, on the Panda's compiled chain (the pybullet plugin's URDF;
    None without it)."""
    from exoframe.control.contact_rate import ContactRate
    from exoframe.kinds.slave import SlaveContext
    from exoframe.kinematics.arm_model import ArmModel
    from exoframe.registry import load_plugin, make_config
    from exoframe.safety.slave_kinematics import EEKinematics

    try:
        cls = load_plugin("slaves", "pybullet")
    except Exception:  # noqa: BLE001 -- the plugin is not installed: no figure
        return None
    slave = cls(make_config("slaves", cls, {"robot": "panda"}), SlaveContext(dt_s=DT))
    guard = ContactRate(EEKinematics(ArmModel.from_slave(slave)), 7, "normal", surface_normal=(0.0, 0.0, 1.0),
                        dq_max_rad_s=slave.dq_max_rad_s)
    q = np.array(slave.q_start_rad, dtype=float)
    dq = np.zeros(7)
    apply, clock = guard.apply, time.perf_counter_ns
    t = np.empty(n, dtype=np.int64)
    for k in range(n):
        dq[:] = DQ[k]
        a = clock()
        apply(q, dq)
        t[k] = clock() - a
    return _with_samples(t, digest(dq))


def _cpu_per_tick(n: int, DQ, TAU, Z, B, g) -> dict:
    """Both ports' cost per tick in thread CPU time: alternating layer / empty blocks of :data:`BLOCK` ticks."""
    mp, sp = MasterPassivity(DT), SlavePassivity(DT)
    smp, rep = MasterSample(), SlaveReport()
    tau = np.zeros(7)
    dq, ref = smp.dq_rad_s, smp.ee_pos_m
    rep.wrench_n[:3] = (0.0, 0.0, 20.0)
    force = rep.wrench_n
    m_apply, s_apply = mp.apply, sp.apply
    tns = time.thread_time_ns

    def empty(*_a) -> None:
        return None

    def block_ns(lo: int, master, slave) -> int:
        """Thread CPU time of ticks lo .. lo + BLOCK: the same inputs set, then ``master`` and ``slave`` called."""
        t0 = tns()
        for k in range(lo, lo + BLOCK):
            dq[:] = DQ[k]
            tau[:] = TAU[k]
            ref[2] = Z[k]
            budget = B[k]
            master(tau, g, dq, budget)
            slave(ref, True, force, 0.5, budget)
        return tns() - t0

    blocks = max(1, n // BLOCK)
    per_tick = np.empty(blocks, dtype=np.int64)
    for j in range(blocks):  # the layer's block, then the same block with empty calls: their difference per tick
        lo = j * BLOCK
        layer = block_ns(lo, m_apply, s_apply)
        per_tick[j] = (layer - block_ns(lo, empty, empty)) // BLOCK
    out = _percentiles(np.maximum(per_tick, 0))
    out["block"] = BLOCK
    out[DIGEST_KEY] = digest(mp.state, sp.state)
    return out
