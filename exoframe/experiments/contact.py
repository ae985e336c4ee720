"""Closed-loop 7-DOF contact: the four feedback strategies against a surface, in one table.

Each configuration is a full in-process session (``exoframe.runtime.build_session``): the simulated
exoskeleton in ``dynamic`` mode (pinocchio forward dynamics of the worn arm, the operator an impedance
pulling the hand along an intended figure-eight), the scaled-pose mapping, and the slave (default the pybullet
Panda) in its torque-level Cartesian impedance mode. F_ext from the contacts -> F_ref = lambda_f F_ext (eq. 7)
-> strategy -> tau_h (eq. 16) -> exoskeleton motion -> slave. Everything except the feedback plugin is
identical across C0-C3.

The default scene is a table under the Panda's hand (the ready pose points the gripper down, so the fingers
lead): top at ``TABLE_TOP_M``, a stated contact law (a stiff lab table, not pybullet's infinitely rigid contact,
nearly inelastic at the touch: ``TABLE_DISSIPATION_S_M``). The figure-eight is drawn in the y-z plane, so the
hand moves along the table and, at the figure's low lobes, down onto it along the normal at a careful
operator's few cm/s (``DEFAULT_MASTER``).
``wall_x_m`` instead gives the older wall facing the robot (there the wrist, not the hand, touches first).

Metrics per configuration:
- ``peak_force_n`` / ``rms_force_n``: |F_ext| over the ticks in contact (|F_ext| > 0.5 N, as summary.json);
- ``free_rms_error_m``: RMS of |intended hand - exo hand| (the operator's intent vs the master) over the
  free-space ticks (engaged, no contact; with a wall also the slave target at least ``free_margin_m`` in front
  of it);
- ``free_slave_rms_m``: RMS of |slave end-effector - slave target| over the same ticks.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from exoframe.builtin.sim_master import HAND_MASS_KG
from exoframe.runtime.trace import CONTACT_METRIC_N, FIRST_TOUCH_S, contact_metrics

CONFIGS = {"C0": "none", "C1": "force-reflection", "C2": "virtual-compliance", "C3": "force-blend"}
#: what each in-tree strategy is, for legends and tables (the paper's ablation names)
STRATEGY_NAMES = {"none": "no feedback", "force-reflection": "force reflection",
                  "virtual-compliance": "force reflection + virtual compliance",
                  "force-blend": "force reflection + compliance, force-triggered blend"}
#: the wall: robot-facing surface at x = WALL_X_M in the Panda base frame, normal +x (away from the robot)
WALL_X_M = 0.37
#: the default surface: a table top at z = TABLE_TOP_M (Panda base frame), about 8 mm below the fingertips at
#: the ready pose, so the figure-eight's low lobes press the hand into it
TABLE_TOP_M = 0.465
#: a stiff lab table, in the 1e4-1e5 N/m of real "rigid" surfaces (log-middle), and a light damping
#: (damping ratio 0.1 for the ~3 kg effective hand mass: 2 * 0.1 * sqrt(3e4 * 3) = 60 N s/m; no measured source)
TABLE_STIFFNESS_N_M = 3e4
TABLE_DAMPING_N_S_M = 60.0
#: the table's restitution at the operator's approach speed: a torque-controlled Panda's impact on a rigid
#: surface is inelastic (Aouaj, Padois, Saccon 2021, arXiv:2010.08220; van Steen et al. 2024, arXiv:2411.06319:
#: the rigid inelastic impact map predicts measured post-impact velocities within 3.1 %); a finite Hunt-Crossley
#: damping cannot give exactly 0, so "nearly": 0.05 at 3 cm/s
TABLE_RESTITUTION = 0.05
TABLE_APPROACH_M_S = 0.03
#: the Hunt-Crossley damping factor (F = K x + (B + alpha K x) dx/dt, ``exoframe.kinds.scene``) that gives it:
#: for alpha v_in >> 1 the restitution is 1 / (alpha v_in) (Marhefka and Orin 1999; the law's energy balance,
#: ``plugins/exoframe-mujoco/tests/test_mujoco_hunt_crossley.py``): 1 / (0.05 * 0.03) = 667 s/m
TABLE_DISSIPATION_S_M = 1.0 / (TABLE_RESTITUTION * TABLE_APPROACH_M_S)
#: the operator: a 0.2 m wide figure-eight in the y-z plane at 0.15 Hz; its normal (z) speed at the touch is
#: about 3 cm/s, a careful operator's approach. The operator's hand (de Leva 1996, ``sim_master.HAND_MASS_KG``)
#: is part of the worn arm's dynamics: without it the exo's wrist (5e-4 kg m^2) under the envelope's limit
#: damping (0.76 N m s/rad) has kd dt / I = 2.6-3.0 > 2 at 500 Hz and rings at 250 Hz once the limit engages
DEFAULT_MASTER = {"mode": "dynamic", "plane": "yz", "width_m": 0.2, "freq_hz": 0.15, "hand_mass_kg": HAND_MASS_KG}
#: the slave settings the experiment adds to the plugin's config (when the plugin is one of these): the
#: torque-level impedance mode; 800 N/m so that the ~2 cm the target presses into the table gives ~16 N
CONTACT_SLAVE_CONFIG = {
    "pybullet": {"control_mode": "impedance", "impedance": {"translational_stiffness_n_m": [800.0] * 3}},
    "mujoco": {"control_mode": "impedance", "impedance": {"translational_stiffness_n_m": [800.0] * 3}},
}
#: the slave plugin of the experiment (``--slave``: any registered slave plugin); its config is the profile's
#: when the profile names that plugin, else the plugin's defaults, unless ``slave_config`` is given
DEFAULT_SLAVE = "pybullet"


def wall_scene(surface_m: float = WALL_X_M) -> dict:
    """The ``[scene]`` table with one wall facing the robot at x = ``surface_m`` (m)."""
    return {"obstacles": [{"kind": "wall", "axis": "x", "surface_m": surface_m}]}


def table_scene(top_m: float = TABLE_TOP_M, stiffness_n_m: float = TABLE_STIFFNESS_N_M,
                damping_n_s_m: float = TABLE_DAMPING_N_S_M,
                dissipation_s_m: float | None = TABLE_DISSIPATION_S_M) -> dict:
    """The ``[scene]`` table with one table under the hand: top at z = ``top_m`` (m), contact stiffness (N/m),
    damping (N s/m) and Hunt-Crossley damping factor (s/m; None: a Kelvin-Voigt table). pybullet realises the
    stiffness and damping (its plugin has no Hunt-Crossley term), MuJoCo all three (docs/control.md)."""
    ob = {"kind": "table", "top_m": top_m, "center_xy_m": [0.35, 0.0], "half_size_xy_m": [0.25, 0.4],
          "contact_stiffness_n_m": stiffness_n_m, "contact_damping_n_s_m": damping_n_s_m}
    if dissipation_s_m is not None:
        ob["contact_dissipation_s_m"] = dissipation_s_m
    return {"obstacles": [ob]}


def law_table_scene(contact_law: str = "hunt-crossley", stiffness_n_m: float | None = None) -> dict:
    """:func:`table_scene` for a ``--contact-law`` (``hunt-crossley``: the default nearly inelastic table;
    ``elastic``: Kelvin-Voigt, the same K and B without alpha) and a ``--table-stiffness`` (N/m; None: 3e4)."""
    from exoframe.experiments.bounces import CONTACT_LAWS

    if contact_law not in CONTACT_LAWS:
        raise ValueError(f"contact law {contact_law!r}; allowed: {', '.join(CONTACT_LAWS)}")
    k = TABLE_STIFFNESS_N_M if stiffness_n_m is None else float(stiffness_n_m)
    if not (k > 0 and np.isfinite(k)):
        raise ValueError(f"table stiffness {stiffness_n_m!r} N/m; allowed: a finite number > 0")
    return table_scene(stiffness_n_m=k, dissipation_s_m=TABLE_DISSIPATION_S_M if contact_law == "hunt-crossley"
                       else None)


def case_profile(profile, lambda_f: float | None = None, passivity: bool | None = None):
    """``profile`` with ``--lambda-f`` (teleop.lambda_f) and ``--passivity on|off`` applied (None: as is)."""
    from exoframe.control.passivity import with_passivity

    if lambda_f is not None:
        profile = profile.model_copy(update={"teleop": profile.teleop.model_copy(update={"lambda_f": float(lambda_f)})})
        type(profile.teleop).model_validate(profile.teleop.model_dump())  # the profile's own bounds on lambda_f
    return with_passivity(profile, passivity) if passivity is not None else profile


def force_loop_numbers(k_slave_n_m: float = 800.0, k_surface_n_m: float = TABLE_STIFFNESS_N_M,
                       lambda_f: float = 0.5, scale: float = 1.0, k_op_n_m: float = 400.0,
                       b_op_n_s_m: float = 40.0, hand_mass_kg: float | None = None) -> dict:
    """The quasi-static force loop of the position-forward / force-feedback scheme, in closed form.

    In contact the slave's impedance spring K_s and the surface k in series press with K_eff = K_s k / (K_s + k)
    on the scaled master displacement, and F_ref = lambda_f F comes back to the hand: an extra stiffness
    lambda_f s K_eff in parallel with the operator's K_op. The loop gain at low frequency is
    L0 = lambda_f s K_eff / K_op (< 1: the small-gain condition holds while the hand's admittance peaks at
    DC, i.e. for a hand damping ratio >= 1/sqrt(2)). ``hand_mass_kg`` (default: the exo model's Cartesian
    mass along z at the home posture, from pinocchio) gives the damping ratios free and in contact.
    Returns {"k_eff_n_m", "reflected_stiffness_n_m", "loop_gain", "hand_mass_kg", "zeta_free", "zeta_contact"}.
    """
    if hand_mass_kg is None:
        from exoframe.exo.model import ExoModel

        arm = ExoModel(339.0, 256.0)
        arm.update(arm.home_q_rad)
        jp = arm.jac_p
        hand_mass_kg = float(np.linalg.inv(jp @ np.linalg.solve(arm.mass_matrix(arm.home_q_rad), jp.T))[2, 2])
    k_eff = k_slave_n_m * k_surface_n_m / (k_slave_n_m + k_surface_n_m)
    k_ref = lambda_f * scale * k_eff
    return {"k_eff_n_m": k_eff, "reflected_stiffness_n_m": k_ref, "loop_gain": k_ref / k_op_n_m,
            "hand_mass_kg": hand_mass_kg,
            "zeta_free": b_op_n_s_m / (2.0 * np.sqrt(k_op_n_m * hand_mass_kg)),
            "zeta_contact": b_op_n_s_m / (2.0 * np.sqrt((k_op_n_m + k_ref) * hand_mass_kg))}


def slave_config_for(profile, slave: str, slave_config: dict | None = None) -> dict:
    """The slave plugin config the experiment uses for ``slave`` (a registered slave plugin name)."""
    if slave_config is not None:
        return dict(slave_config)
    pc = profile.plugins.slave
    cfg = dict(pc.config) if pc.name == slave else {}
    cfg.update(CONTACT_SLAVE_CONFIG.get(slave, {}))
    return cfg


def run_one(profile, feedback: str, duration_s: float, rate_hz: float, scene: dict, master_config: dict,
            out_dir: Path | None = None, free_margin_m: float = 0.005, wall_x_m: float | None = None,
            slave: str = DEFAULT_SLAVE, slave_config: dict | None = None, series: dict | None = None,
            link_delay_ticks: int = 0) -> dict:
    """One session with ``feedback``; returns the metrics (and writes the session's files to ``out_dir``).
    ``series``: when given, filled with the run's time (s), |F_ext| (N) and the force vector (``force_xyz_n``,
    slave base frame, N), intended, master and slave hand paths and the lower port energy of the passivity
    layer (J). ``link_delay_ticks``: one-way in-process link delay."""
    from exoframe.experiments.bounces import case_metrics
    from exoframe.runtime import RunOptions, build_session

    opts = RunOptions(feedback=feedback, feedback_config={}, master_config=dict(master_config), scene=scene,
                      slave=slave, slave_config=slave_config_for(profile, slave, slave_config),
                      duration_s=duration_s, rate_hz=rate_hz, clock="sim",
                      out_dir=str(out_dir) if out_dir else None, link_delay_ticks=int(link_delay_ticks))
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
    rows, idx = session.trace.rows(), session.trace.index
    m = contact_metrics(rows, idx, intended, wall_x_m, free_margin_m)
    m["faults"] = len(summary.get("faults", []))
    m.update(case_metrics(rows, idx, summary.get("faults", [])))
    m["latch_clearance_m"] = summary.get("latch_clearance_m")  # the scene's clearance at the latch, m
    if series is not None:
        k = rows.shape[0]
        series.update(t_s=np.arange(k) / rate_hz,
                      force_n=np.nan_to_num(np.linalg.norm(rows[:, idx["f_x"]: idx["f_x"] + 3], axis=1)),
                      force_xyz_n=rows[:, idx["f_x"]: idx["f_x"] + 3].copy(),
                      intended_m=intended[:k].copy(), master_m=rows[:, idx["ee_h_x"]: idx["ee_h_x"] + 3].copy(),
                      slave_m=rows[:, idx["ee_r_x"]: idx["ee_r_x"] + 3].copy(),
                      target_m=rows[:, idx["target_x"]: idx["target_x"] + 3].copy(),
                      energy_j=np.minimum(rows[:, idx["pas_m_w_j"]], rows[:, idx["pas_s_w_j"]]))
    return m


def run_contact(profile, duration_s: float = 6.0, rate_hz: float = 500.0, out_dir: Path | None = None,
                configs: dict | None = None, wall_x_m: float | None = None, master_config: dict | None = None,
                slave: str = DEFAULT_SLAVE, slave_config: dict | None = None,
                series: dict | None = None, contact_law: str = "hunt-crossley",
                table_stiffness_n_m: float | None = None, link_delay_ticks: int = 0, lambda_f: float | None = None,
                passivity: bool | None = None) -> dict:
    """Every configuration in ``configs`` (default C0-C3); {label: metrics, "params": {...}}.
    The scene is :func:`law_table_scene` (``contact_law``, ``table_stiffness_n_m``), or the wall of
    :func:`wall_scene` at x = ``wall_x_m`` (m) when given. ``link_delay_ticks``: one-way link delay;
    ``lambda_f`` / ``passivity`` (None: the profile's) override the profile (:func:`case_profile`).
    ``series``: when given, filled per label with the run's time series (see :func:`run_one`).
    Each label's metrics carry the stability keys (``exoframe.experiments.stability``), so any one case of
    ``experiment stability`` can be run alone here."""
    configs = configs or CONFIGS
    profile = case_profile(profile, lambda_f, passivity)
    scene = wall_scene(wall_x_m) if wall_x_m is not None else law_table_scene(contact_law, table_stiffness_n_m)
    mcfg = dict(DEFAULT_MASTER, **(master_config or {}))
    result = {}
    from exoframe.progress import over

    for label, name in over(configs.items(), "contact", lambda kv: f"{kv[0]} {kv[1]}"):
        sub = (out_dir / label) if out_dir else None
        one = {} if series is not None else None
        result[label] = run_one(profile, name, duration_s, rate_hz, scene, mcfg, sub, wall_x_m=wall_x_m,
                                slave=slave, slave_config=slave_config, series=one, link_delay_ticks=link_delay_ticks)
        result[label].update(strategy=label, contact_law=contact_law if wall_x_m is None else "wall",
                             stiffness_n_m=scene["obstacles"][0].get("contact_stiffness_n_m"),
                             delay_ticks=int(link_delay_ticks), passivity=bool(profile.safety.passivity.enabled))
        if series is not None:
            series[label] = one
    result["params"] = {"profile": profile.name, "duration_s": duration_s, "rate_hz": rate_hz,
                        "scene": scene, "master_config": mcfg, "configs": configs, "slave": slave,
                        "slave_config": slave_config_for(profile, slave, slave_config),
                        "lambda_f": profile.teleop.lambda_f, "scale": profile.teleop.scale,
                        "contact_law": contact_law, "link_delay_ticks": int(link_delay_ticks),
                        "passivity": bool(profile.safety.passivity.enabled),
                        "control": profile.control.model_dump(mode="json", exclude_defaults=True)}
    return result


def format_table(result: dict) -> str:
    """The contact experiment's result as a text table, one row per configuration (the peak, and apart its
    first touch's and the sustained contact's, :func:`~exoframe.runtime.trace.contact_metrics`)."""
    lines = [f"{'config':6s} {'peak F (N)':>10s} {'1st touch':>9s} {'sustained':>9s} {'RMS F (N)':>10s} "
             f"{'free err master (mm)':>21s} {'free err slave (mm)':>20s} {'contact ticks':>13s} {'faults':>6s}"]
    names = (result.get("params") or {}).get("configs") or CONFIGS
    for label, m in result.items():
        if label == "params":
            continue
        fe = f"{m['free_rms_error_m'] * 1e3:21.2f}" if m["free_rms_error_m"] is not None else f"{'-':>21s}"
        fs = f"{m['free_slave_rms_m'] * 1e3:20.2f}" if m["free_slave_rms_m"] is not None else f"{'-':>20s}"
        lines.append(f"{label:6s} {m['peak_force_n']:10.2f} {m['first_touch_peak_n']:9.2f} "
                     f"{m['sustained_peak_n']:9.2f} {m['rms_force_n']:10.2f} {fe} {fs} "
                     f"{m['contact_ticks']:13d} {m['faults']:6d}")
    lines += ["", "configs: " + ", ".join(f"{k} {STRATEGY_NAMES.get(v, v)} ({v})" for k, v in names.items()),
              "columns: peak F: largest |F_ext| on the slave, N; 1st touch: the peak within the first "
              f"{FIRST_TOUCH_S * 1e3:g} ms of each contact; sustained: the peak after that; RMS F: over the contact "
              "ticks; free err master: RMS of the operator's hand vs the intended figure-eight point out of "
              "contact, mm; free err slave: RMS of the slave's end-effector vs its scaled target out of contact, "
              f"mm; contact ticks: ticks with |F_ext| > {CONTACT_METRIC_N:g} N; faults: recorded faults"]
    return "\n".join(lines)


def strategy_label(label: str, configs: dict | None = None) -> str:
    """A legend's name for configuration ``label``: ``C1 force reflection``; an outside strategy by its name."""
    name = (configs or CONFIGS).get(label, label)
    return f"{label} {STRATEGY_NAMES[name]}" if name in STRATEGY_NAMES else (
        label if label == name else f"{label} {name}")


def tcp_clearance_m(series: dict, surface_m: float, axis: int) -> float | None:
    """How far the plotted point (the slave's end-effector frame, between the fingertips) stays from the
    surface while touching it: the median over contact ticks of its distance along ``axis`` (z for the table,
    x for the wall), m. The hand's collision geometry (the fingers) reaches below that frame, so this is the
    geometry's offset, not a gap in the contact. None when nothing touched."""
    d = []
    for s in series.values():
        touching = np.asarray(s["force_n"]) > CONTACT_METRIC_N
        if touching.any():
            d.append(np.abs(np.asarray(s["slave_m"])[touching, axis] - surface_m))
    return float(np.median(np.concatenate(d))) if d else None


def plot(series: dict, out_dir: Path, wall_x_m: float | None = None, configs: dict | None = None) -> list[Path]:
    """Force against time for every configuration on one figure, and the slave's hand paths (base frame) beside
    the surface: y-z over the table top, or x-z beside the wall at ``wall_x_m`` (m) when given; ``series`` from
    :func:`run_contact`. Returns the written files."""
    from exoframe.runtime.plotting import pyplot, save_figure

    plt = pyplot()
    out_dir.mkdir(parents=True, exist_ok=True)
    fig, (ax_f, ax_p) = plt.subplots(1, 2, figsize=(14, 4.8))
    h = 0 if wall_x_m is not None else 1  # the horizontal axis of the path plot: x (wall) or y (table)
    for label, s in series.items():
        name = strategy_label(label, configs)
        ax_f.plot(s["t_s"], s["force_n"], lw=1.1, label=name)
        ax_p.plot(s["slave_m"][:, h] * 1e3, s["slave_m"][:, 2] * 1e3, lw=1.0, label=f"{label} slave")
    first_label, first = next(iter(series.items()))
    ax_p.plot(first["target_m"][:, h] * 1e3, first["target_m"][:, 2] * 1e3, "k:", lw=0.8,
              label=f"{first_label} target")
    surface = wall_x_m if wall_x_m is not None else TABLE_TOP_M
    gap = tcp_clearance_m(series, surface, 0 if wall_x_m is not None else 2)
    line = ax_p.axvline if wall_x_m is not None else ax_p.axhline
    line(surface * 1e3, color="grey", lw=1.0, label="wall" if wall_x_m is not None else "table top")
    if gap is not None:  # the plotted point is the end-effector frame; the fingers reach past it
        line((surface - gap if wall_x_m is not None else surface + gap) * 1e3, color="grey", lw=0.8, ls="--",
             label=f"end-effector frame while touching ({gap * 1e3:.1f} mm: the fingers below it touch)")
    ax_f.set_xlabel("time (s)")
    ax_f.set_ylabel("|F_ext| (N)")
    ax_f.set_title("contact force per feedback strategy")
    ax_f.legend(loc="upper left", fontsize=7, title="strategy", title_fontsize=7)
    ax_p.set_xlabel(f"{'xy'[h]} (mm, slave base)")
    ax_p.set_ylabel("z (mm)")
    ax_p.set_title("slave end-effector paths (base frame)")
    ax_p.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, borderaxespad=0.0)
    return [save_figure(fig, out_dir / "contact.png", dpi=110)]
