"""Closed-loop 7-DOF contact: the four feedback strategies against a wall, in one table.

Each configuration is a full in-process session (``exoframe.runtime.build_session``): the simulated
exoskeleton in ``dynamic`` mode (pinocchio forward dynamics of the worn arm, the operator an impedance
pulling the hand along an intended figure-eight drawn in the x-z plane, i.e. towards and away from the
robot), the scaled-pose mapping, and the pybullet Panda with a rigid wall from the scene config. F_ext from
the contacts -> F_ref = lambda_f F_ext (eq. 7) -> strategy -> tau_h (eq. 16) -> exoskeleton motion -> slave.
Everything except the feedback plugin is identical across C0-C3.

Metrics per configuration:
- ``peak_force_n`` / ``rms_force_n``: |F_ext| over the ticks in contact (|F_ext| > 0.5 N, as summary.json);
- ``free_rms_error_m``: RMS of |intended hand - exo hand| (the operator's intent vs the master) over the
  free-space ticks (no contact and the slave target at least ``free_margin_m`` in front of the wall);
- ``free_slave_rms_m``: RMS of |slave end-effector - slave target| over the same ticks.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from exoframe.runtime.trace import contact_metrics

CONFIGS = {"C0": "none", "C1": "force-reflection", "C2": "virtual-compliance", "C3": "force-blend"}
#: the wall: robot-facing surface at x = WALL_X_M in the Panda base frame, normal +x (away from the robot)
WALL_X_M = 0.37
DEFAULT_MASTER = {"mode": "dynamic", "plane": "xz", "width_m": 0.1, "freq_hz": 0.5}


def wall_scene(surface_m: float = WALL_X_M) -> dict:
    """The ``[scene]`` table with one wall facing the robot at x = ``surface_m`` (m)."""
    return {"obstacles": [{"kind": "wall", "axis": "x", "surface_m": surface_m}]}


def run_one(profile, feedback: str, duration_s: float, rate_hz: float, scene: dict, master_config: dict,
            out_dir: Path | None = None, free_margin_m: float = 0.005, wall_x_m: float = WALL_X_M) -> dict:
    """One session with ``feedback``; returns the metrics (and writes the session's files to ``out_dir``)."""
    from exoframe.runtime import RunOptions, build_session

    opts = RunOptions(feedback=feedback, feedback_config={}, master_config=dict(master_config), scene=scene,
                      duration_s=duration_s, rate_hz=rate_hz, clock="sim",
                      out_dir=str(out_dir) if out_dir else None)
    session = build_session(profile, opts)
    n = session.n_ticks
    intended = np.full((n, 3), np.nan)
    device = session.master.device
    path = getattr(device, "path", None)
    buf_p, buf_v = np.zeros(3), np.zeros(3)

    def before_tick(sess, i, t):
        if path is not None:  # the operator's intended hand point at this tick (simulated operator only)
            path.sample(t, buf_p, buf_v)
            intended[i] = buf_p

    session.run(before_tick=before_tick)
    summary = session.write_outputs(out_dir) if out_dir else session.summary()
    m = contact_metrics(session.trace.rows(), session.trace.index, intended, wall_x_m, free_margin_m)
    m["faults"] = len(summary.get("faults", []))
    return m


def run_contact(profile, duration_s: float = 6.0, rate_hz: float = 500.0, out_dir: Path | None = None,
                configs: dict | None = None, wall_x_m: float = WALL_X_M, master_config: dict | None = None) -> dict:
    """Every configuration in ``configs`` (default C0-C3); {label: metrics, "params": {...}}."""
    configs = configs or CONFIGS
    scene = wall_scene(wall_x_m)
    mcfg = dict(DEFAULT_MASTER, **(master_config or {}))
    result = {}
    for label, name in configs.items():
        sub = (out_dir / label) if out_dir else None
        result[label] = run_one(profile, name, duration_s, rate_hz, scene, mcfg, sub, wall_x_m=wall_x_m)
    result["params"] = {"profile": profile.name, "duration_s": duration_s, "rate_hz": rate_hz,
                        "scene": scene, "master_config": mcfg, "configs": configs,
                        "lambda_f": profile.teleop.lambda_f, "scale": profile.teleop.scale,
                        "control": profile.control.model_dump(mode="json", exclude_defaults=True)}
    return result


def format_table(result: dict) -> str:
    """The contact experiment's result as a text table, one row per configuration."""
    lines = [f"{'config':6s} {'peak F (N)':>10s} {'RMS F (N)':>10s} {'free err master (mm)':>21s} "
             f"{'free err slave (mm)':>20s} {'contact ticks':>13s} {'faults':>6s}"]
    for label, m in result.items():
        if label == "params":
            continue
        fe = f"{m['free_rms_error_m'] * 1e3:21.2f}" if m["free_rms_error_m"] is not None else f"{'-':>21s}"
        fs = f"{m['free_slave_rms_m'] * 1e3:20.2f}" if m["free_slave_rms_m"] is not None else f"{'-':>20s}"
        lines.append(f"{label:6s} {m['peak_force_n']:10.2f} {m['rms_force_n']:10.2f} {fe} {fs} "
                     f"{m['contact_ticks']:13d} {m['faults']:6d}")
    return "\n".join(lines)

