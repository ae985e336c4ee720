"""The figure-eight experiment (paper Fig. 8): the simulated exoskeleton draws a figure-eight, the slave
reproduces it through a mapping, in a full session (master station, link, mapping, slave safety, slave).

Per mapping it reports, over the engaged ticks, the servo tracking: ``tracking_rms_m`` / ``tracking_max_m``
(slave end-effector vs the mapping's scaled target, same tick), ``lag_ms`` (the delay that best aligns the
slave path to that target path, sub-tick by parabolic interpolation) with ``tracking_rms_lag_aligned_m``;
beside it the operator's view, ``end_to_end`` (the slave end-effector vs the scaled master pose at the same
instant, and the lag between them, which includes the link: :mod:`exoframe.runtime.end_to_end`) and
``haptic_round_trip_ms`` (master sample to the torque computed from its answer, p50 / p99), both as in the
run's ``summary.json``; and the IK ``solve_us`` p50/p99. ``link_delay_ticks`` delays the in-process link.
On the same target stream it runs pybullet's own ``calculateInverseKinematics`` (warm-started from its
previous solution, same joint limits) and reports its time per solve, its pose error, and the ratio to
the mapping's solve time. ``direct`` replays the same recorded master poses straight into a fresh mapping +
slave (no link, no slave safety layer), separating what the mapping and slave achieve from the limits the
safety layer imposes (end-effector speed cap, joint acceleration/jerk limits). ``--mapping all`` compares
every installed mapping on the same trajectory.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from exoframe.runtime.end_to_end import best_lag

#: mappings that do not track a Cartesian target (skipped by ``--mapping all`` unless the slave copies joints)
JOINT_SPACE = {"joint-copy"}


def _pct(x) -> dict:
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return {"p50": None, "p99": None, "max": None}
    return {"p50": float(np.percentile(x, 50)), "p99": float(np.percentile(x, 99)), "max": float(x.max())}


class PybulletIKReference:
    """pybullet's ``calculateInverseKinematics`` on the slave's URDF, for comparison on the same targets."""

    def __init__(self, urdf_path: str, joint_names: list[str], ee_frame: str, q_min, q_max, q0) -> None:
        import pybullet as p

        self.p = p
        self.cid = p.connect(p.DIRECT)
        self.body = p.loadURDF(urdf_path, useFixedBase=True, physicsClientId=self.cid)
        names, links, movable = {}, {}, []
        for j in range(p.getNumJoints(self.body, physicsClientId=self.cid)):
            info = p.getJointInfo(self.body, j, physicsClientId=self.cid)
            names[info[1].decode()] = j
            links[info[12].decode()] = j
            if info[2] != p.JOINT_FIXED:
                movable.append(j)
        self.arm = [names[n] for n in joint_names]
        self.pos_in_movable = [movable.index(j) for j in self.arm]
        self.ee = links[ee_frame]
        n_mov = len(movable)
        lo = [0.0] * n_mov
        hi = [0.0] * n_mov
        for k, j in enumerate(movable):
            info = p.getJointInfo(self.body, j, physicsClientId=self.cid)
            lo[k], hi[k] = info[8], info[9]
        for k, m in enumerate(self.pos_in_movable):
            lo[m], hi[m] = float(q_min[k]), float(q_max[k])
        self.lo, self.hi = lo, hi
        self.ranges = [b - a for a, b in zip(lo, hi)]
        self.rest = [0.5 * (a + b) for a, b in zip(lo, hi)]
        for k, m in enumerate(self.pos_in_movable):
            self.rest[m] = float(q0[k])
        self.q = np.array(q0, dtype=float)
        self._set(self.q)

    def _set(self, q) -> None:
        for j, qj in zip(self.arm, q):
            self.p.resetJointState(self.body, j, float(qj), physicsClientId=self.cid)

    def solve(self, pos, quat_xyzw) -> tuple[float, float, float]:
        """One warm-started solve; returns (solve_us, position error m, orientation error rad)."""
        p = self.p
        t0 = time.perf_counter()
        sol = p.calculateInverseKinematics(self.body, self.ee, list(pos), list(quat_xyzw), lowerLimits=self.lo,
                                           upperLimits=self.hi, jointRanges=self.ranges, restPoses=self.rest,
                                           maxNumIterations=20, residualThreshold=1e-5, physicsClientId=self.cid)
        us = (time.perf_counter() - t0) * 1e6
        self.q[:] = [sol[m] for m in self.pos_in_movable]
        self._set(self.q)  # warm start for the next target, and the pose check below
        s = p.getLinkState(self.body, self.ee, computeForwardKinematics=1, physicsClientId=self.cid)
        e_p = float(np.linalg.norm(np.array(s[4]) - pos))
        d = p.getDifferenceQuaternion(s[5], list(quat_xyzw))
        e_r = 2.0 * math.acos(min(1.0, abs(d[3])))
        return us, e_p, e_r

    def close(self) -> None:
        """Disconnect the private pybullet client."""
        self.p.disconnect(physicsClientId=self.cid)


def run_one(profile, mapping: str | None, slave: str | None, duration_s: float, rate_hz: float,
            compare_pybullet: bool = True, link_delay_ticks: int = 0) -> tuple[dict, dict]:
    """Run one session (link delayed by ``link_delay_ticks`` ticks each way); returns (metrics, series) where
    series holds t, target, slave path arrays."""
    from exoframe.runtime import RunOptions, build_session
    from exoframe.runtime.trace import tracking_metrics

    opts = RunOptions(mapping=mapping, slave=slave, duration_s=duration_s, rate_hz=rate_hz, clock="sim",
                      record=True, link_delay_ticks=link_delay_ticks)
    session = build_session(profile, opts)
    n = session.n_ticks
    solve_us = np.full(n, np.nan)

    def grab(sess, i, t):  # the result of tick i-1 is still in place before tick i
        if i > 0:
            solve_us[i - 1] = sess.slave.result.solve_us

    session.run(before_tick=grab)
    if session.ticks_done:
        solve_us[session.ticks_done - 1] = session.slave.result.solve_us
    rows = session.trace.rows()
    idx = session.trace.index
    engaged = rows[:, idx["engaged"]] > 0.5
    t = rows[:, idx["t_s"]]
    tgt = rows[:, idx["target_x"]: idx["target_x"] + 3]
    tq = rows[:, idx["target_qx"]: idx["target_qx"] + 4]
    ee = rows[:, idx["ee_r_x"]: idx["ee_r_x"] + 3]
    resid = rows[:, idx["ik_residual_m"]]
    dt = 1.0 / rate_hz
    e_t, e_tgt, e_ee, e_q = t[engaged], tgt[engaged], ee[engaged], tq[engaged]
    err = np.linalg.norm(e_ee - e_tgt, axis=1)
    lag_s, rms_aligned = best_lag(e_tgt, e_ee, dt) if len(err) > 10 else (math.nan, math.nan)
    su = solve_us[engaged]
    su = su[np.isfinite(su)]
    summary = session.summary()
    out = {
        "mapping": session.plugin_names.get("mapping", mapping),
        "slave": session.plugin_names.get("slave", slave),
        "ticks": int(session.ticks_done),
        "engaged_ticks": int(engaged.sum()),
        **{k: v for k, v in tracking_metrics(rows, idx).items() if k != "engaged_ticks"},
        "lag_ms": lag_s * 1e3,
        "tracking_rms_lag_aligned_m": rms_aligned,
        "path_extent_m": (e_tgt.max(axis=0) - e_tgt.min(axis=0)).tolist() if len(err) else None,
        "ik_residual_max_m": float(resid[engaged].max()) if len(err) else None,
        "ik_unreached_ticks": summary.get("ik_unreached_ticks"),
        "end_to_end": summary["end_to_end"],
        "haptic_round_trip_ms": summary["haptic_round_trip_ms"],
        "solve_us": _pct(su),
        "faults": summary["faults"],
        "wall_time_s": summary["wall_time_s"],
    }
    if compare_pybullet and len(err):
        try:
            q0_col = idx[f"q_r_{session.slave.slave.joint_names[0]}"]
            out["pybullet_ik"] = compare_with_pybullet(session.slave.slave, e_tgt, e_q,
                                                       rows[engaged][0, q0_col:q0_col + session.slave.slave.n_dof], su)
        except Exception as err2:  # noqa: BLE001 - the comparison is optional (e.g. a URDF pybullet rejects)
            out["pybullet_ik"] = {"error": f"{type(err2).__name__}: {err2}"}
    series = {"t": e_t, "target": e_tgt, "slave": e_ee, "err": err, "direct_err": None}
    if len(err):
        try:
            direct, derr = replay_direct(session, rows[engaged], idx, dt)
            out["direct"] = direct
            series["direct_err"] = derr
        except Exception as err3:  # noqa: BLE001
            out["direct"] = {"error": f"{type(err3).__name__}: {err3}"}
    return out, series


def replay_direct(session, rows: np.ndarray, idx: dict, dt_s: float) -> tuple[dict, np.ndarray]:
    """Feed the session's recorded master poses straight into a fresh mapping + slave (same plugins and
    configs, no link and no slave safety layer): what the mapping and the slave alone achieve."""
    from exoframe.kinds.mapping import MappingContext, MappingResult
    from exoframe.kinds.slave import SlaveContext, SlaveState
    from exoframe.messages import MasterSample

    old_s, old_m = session.slave.slave, session.slave.mapping
    slave = type(old_s)(old_s.config, SlaveContext(dt_s=dt_s, scene=old_s.context.scene))
    slave.start()
    try:
        mapping = type(old_m)(old_m.config, MappingContext(slave=slave, scale=old_m.context.scale, dt_s=dt_s,
                                                           profile=old_m.context.profile))
        st = SlaveState(slave.n_dof)
        slave.read(st)
        smp = MasterSample()
        res = MappingResult(slave.n_dof)
        h = idx["ee_h_x"]
        qh = idx[f"q_h_{session.master.exo.joint_names[0]}"]
        err = np.empty(len(rows))
        for k, row in enumerate(rows):
            smp.ee_pos_m[:] = row[h: h + 3]
            smp.ee_quat_xyzw[:] = row[h + 3: h + 7]
            smp.q_rad[:] = row[qh: qh + 7]
            if k == 0:
                mapping.reset(smp, st)
            mapping.map(smp, st, res)
            slave.command(res.q_rad, res.dq_rad_s)
            slave.step()
            slave.read(st)
            err[k] = float(np.linalg.norm(st.ee_pos_m - res.target_pos_m))
    finally:
        slave.close()
    return {"tracking_rms_m": float(math.sqrt(np.mean(err ** 2))), "tracking_max_m": float(err.max())}, err


def compare_with_pybullet(slave, targets: np.ndarray, quats: np.ndarray, q0, our_solve_us) -> dict:
    """Pybullet's IK on the mapping's target stream: time per solve, pose error, ratio to ours."""
    ref = PybulletIKReference(slave.urdf_path, list(slave.joint_names), slave.ee_frame, slave.q_min_rad,
                              slave.q_max_rad, q0)
    try:
        us, ep, er = [], [], []
        for p_t, q_t in zip(targets, quats):
            a, b, c = ref.solve(p_t, q_t)
            us.append(a)
            ep.append(b)
            er.append(c)
    finally:
        ref.close()
    st = _pct(us)
    ours = float(np.percentile(our_solve_us, 50)) if len(our_solve_us) else math.nan
    return {"solve_us": st, "pos_err_rms_m": float(math.sqrt(np.mean(np.square(ep)))),
            "pos_err_max_m": float(np.max(ep)), "rot_err_max_rad": float(np.max(er)),
            "time_ratio_pybullet_over_mapping_p50": st["p50"] / ours if ours and ours > 0 else None}


def plot(series: dict, metrics: dict, path: Path) -> None:
    """3-D paths, per-axis tracking and error over time, in one PNG."""
    from exoframe.runtime.plotting import pyplot, save_figure

    plt = pyplot()
    t, tg, sl, err = series["t"], series["target"], series["slave"], series["err"]
    fig = plt.figure(figsize=(14, 7.5))
    # room between the 3-D panel and the per-axis panels: a 3-D axes' z label sits outside its box, where
    # tight_layout does not look (it collided with the middle panel's y labels)
    gs = fig.add_gridspec(3, 3, width_ratios=[1.3, 1.0, 1.0], wspace=0.45)
    ax = fig.add_subplot(gs[:, 0], projection="3d")
    ax.set_box_aspect(None, zoom=0.82)
    ax.plot(tg[:, 0], tg[:, 1], tg[:, 2], label="master (scaled) target", lw=2)
    ax.plot(sl[:, 0], sl[:, 1], sl[:, 2], "--", label="slave end-effector", lw=1.2)
    # equal scale on all three axes, so the figure-eight is not distorted
    both = np.vstack([tg, sl])
    c = 0.5 * (both.max(axis=0) + both.min(axis=0))
    h = 0.5 * float(np.max(both.max(axis=0) - both.min(axis=0))) + 1e-3
    ax.set_xlim(c[0] - h, c[0] + h)
    ax.set_ylim(c[1] - h, c[1] + h)
    ax.set_zlim(c[2] - h, c[2] + h)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]", labelpad=6)
    from matplotlib.ticker import MaxNLocator

    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):  # 4 ticks an axis: the 3-D tick labels do not run together
        axis.set_major_locator(MaxNLocator(4))
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(f"{metrics['mapping']} on {metrics['slave']}")
    for k, name in enumerate("xyz"):
        a = fig.add_subplot(gs[k, 1])
        a.plot(t, tg[:, k], label="target")
        a.plot(t, sl[:, k], "--", label="slave")
        a.set_ylabel(f"{name} [m]")
        if k == 0:
            a.legend(fontsize=8)
            a.set_title("per axis (slave base frame)", fontsize=9)
        if k == 2:
            a.set_xlabel("t [s]")
    a = fig.add_subplot(gs[:, 2])
    a.plot(t, err * 1e3, label="session (with slave safety layer)")
    if series.get("direct_err") is not None:
        a.plot(t[: len(series["direct_err"])], series["direct_err"] * 1e3, label="mapping + slave only")
        a.legend(fontsize=8)
    a.set_xlabel("t [s]")
    a.set_ylabel("|slave - target| [mm]")
    e2e = metrics.get("end_to_end") or {}
    e2e_txt = (f"\nend to end RMS {e2e['tracking_rms_m'] * 1e3:.2f} mm, lag {e2e['lag_ms']:.1f} ms"
               if e2e.get("tracking_rms_m") is not None and e2e.get("lag_ms") is not None else "")
    a.set_title(f"servo RMS {metrics['tracking_rms_m'] * 1e3:.2f} mm, max {metrics['tracking_max_m'] * 1e3:.2f} mm, "
                f"lag {metrics['lag_ms']:.1f} ms{e2e_txt}", fontsize=9)
    fig.subplots_adjust(left=0.02, right=0.98, top=0.9, bottom=0.08)
    save_figure(fig, path, dpi=110, layout=False)


def installed_mappings() -> list[str]:
    """The installed Cartesian mappings (``--mapping all``): every mapping but the joint-space ones."""
    from exoframe import registry

    return [p.name for p in registry.list_plugins("mappings") if p.name not in JOINT_SPACE]


def run_figure8(profile, mapping: str | None = None, slave: str | None = None, duration_s: float = 10.0,
                rate_hz: float = 500.0, out_dir: str | Path | None = None, compare_pybullet: bool = True,
                link_delay_ticks: int = 0) -> dict:
    """Run the experiment for one mapping or ``"all"``; writes figure8.json (+ one PNG per mapping) to out_dir."""
    names = installed_mappings() if mapping == "all" else [mapping]
    results = {}
    out = Path(out_dir) if out_dir else None
    if out:
        out.mkdir(parents=True, exist_ok=True)
    from exoframe.progress import over

    for name in over(names, "figure8", lambda n: str(n or "profile's mapping")):
        try:
            m, series = run_one(profile, name, slave, duration_s, rate_hz, compare_pybullet, link_delay_ticks)
        except Exception as err:  # noqa: BLE001 - one broken mapping does not hide the others
            results[name or "profile"] = {"error": f"{type(err).__name__}: {err}"}
            continue
        results[m["mapping"]] = m
        if out:
            plot(series, m, out / f"figure8_{m['mapping']}.png")
    doc = {"duration_s": duration_s, "rate_hz": rate_hz, "link_delay_ticks": link_delay_ticks, "profile": profile.name,
           "results": results}
    if out:
        from exoframe.runtime.outputs import write_json_atomic

        write_json_atomic(out / "figure8.json", doc)
    return doc


def _or_nan(x) -> float:
    return float("nan") if x is None else float(x)


def table(doc: dict) -> str:
    """A fixed-width comparison table of the results."""
    hdr = (f"{'mapping':<14}{'RMS mm':>8}{'max mm':>8}{'lag ms':>8}{'RMS@lag':>9}{'e2e RMS':>9}{'e2e lag':>8}"
           f"{'RTT p50':>8}{'RTT p99':>8}{'direct RMS':>11}"
           f"{'direct max':>11}{'IK p50 us':>10}{'IK p99 us':>10}{'pyb p50':>9}{'pyb/IK':>7}{'pyb err mm':>11}")
    lines = [hdr, "-" * len(hdr)]
    for name, m in doc["results"].items():
        if "error" in m:
            lines.append(f"{name:<14} error: {m['error']}")
            continue
        pb = m.get("pybullet_ik", {})
        ratio = pb.get("time_ratio_pybullet_over_mapping_p50")
        d = m.get("direct", {})
        e2e = m.get("end_to_end") or {}
        rt = m.get("haptic_round_trip_ms") or {}
        nan = float("nan")
        lines.append(
            f"{name:<14}{m['tracking_rms_m'] * 1e3:8.3f}{m['tracking_max_m'] * 1e3:8.3f}{m['lag_ms']:8.1f}"
            f"{m['tracking_rms_lag_aligned_m'] * 1e3:9.3f}"
            f"{_or_nan(e2e.get('tracking_rms_m')) * 1e3:9.3f}{_or_nan(e2e.get('lag_ms')):8.1f}"
            f"{_or_nan(rt.get('p50')):8.2f}{_or_nan(rt.get('p99')):8.2f}"
            f"{d.get('tracking_rms_m', nan) * 1e3:11.4f}"
            f"{d.get('tracking_max_m', float('nan')) * 1e3:11.4f}{m['solve_us']['p50']:10.1f}"
            f"{m['solve_us']['p99']:10.1f}"
            f"{(pb.get('solve_us') or {}).get('p50', float('nan')):9.1f}"
            f"{ratio if ratio is not None else float('nan'):7.2f}"
            f"{pb.get('pos_err_rms_m', float('nan')) * 1e3:11.3f}")
    return "\n".join(lines + ["", "columns:"] + [f"  {k:<11} {v}" for k, v in COLUMNS.items()])


#: the table's column headers, defined (printed under it)
COLUMNS = {
    "RMS mm": "slave end-effector vs the mapping's scaled target, same tick: RMS (max mm: largest), engaged ticks",
    "lag ms": "the delay that best aligns the slave's path to the target's; RMS@lag: the RMS error so aligned, mm",
    "e2e RMS": "end to end: slave end-effector vs the scaled master pose at the same instant, mm (e2e lag: ms)",
    "RTT p50": "haptic round trip, master sample to the torque computed from its answer, ms (p50, p99)",
    "direct RMS": "the same master poses replayed straight into a fresh mapping + slave (no link, no safety "
                  "layer): RMS and max tracking error, mm",
    "IK p50 us": "the mapping's IK solve time per tick, us (p50, p99)",
    "pyb p50": "pybullet's calculateInverseKinematics on the same targets, us per solve; pyb/IK: its p50 over "
               "the mapping's; pyb err mm: its RMS position error",
}

