"""The 1-DoF normal-contact ablation of the paper's Table 3: C0-C3 against a rigid virtual wall.

One axis n (the master end-effector normal). Physics, identical for all four configurations:

- operator: an impedance around the intended motion n_i(t) = A (1 - cos 2 pi f t) / 2,
  F_op = K_op (n_i - n_h) + B_op (dn_i - dn_h), so the feedback can push the hand back;
- master (exoskeleton along n): m_h d2n_h = F_op + tau_h, with gravity cancelled (G_h is exactly
  compensated in 1-DoF), tau_h from eq. (16) with q_d0 = n_h, the reading of the master sensor (eq. 8);
- slave: m_r d2n_r = K_r (s n_h - n_r) + D_r (s dn_h - dn_r) - F_wall (a position-servoed arm tracking the
  scaled master, command sampled once per tick);
- wall at n_w: F_wall = max(0, k_w (n_r - n_w) + b_w dn_r) while n_r > n_w (unilateral, rigid);
- F_ext,r = -F_wall reaches the master one tick later (the link), F_ref = lambda_f F_ext,r (eq. 7).

The strategies are the real plugins (``none``, ``force-reflection``, ``virtual-compliance``,
``force-blend``) run through the FeedbackStrategy API, the axis embedded as joint 3 of a 7-joint master
with J_p,h = [I_3 | 0] (so 1 m per unit "joint"; gains are then N/m). Physics is integrated with
semi-implicit Euler at ``substeps`` per control tick.

Metrics: peak F_wall (N); RMS F_wall over the contact phase (N); RMS of the master's tracking error
n_i - n_h over the free-space phase (m). The phases come from the task (the operator intends the slave
beyond the wall or not), so they are the same ticks for every configuration.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from exoframe.builtin.strategies import make_strategy
from exoframe.control.config import ControlConfig
from exoframe.kinds.feedback import FeedbackInput, FeedbackOutput

#: configuration label -> feedback plugin name (the paper's cumulative ablation)
CONFIGS = {"C0": "none", "C1": "force-reflection", "C2": "virtual-compliance", "C3": "force-blend"}
AXIS = 2  # the normal axis is z / joint 3 of the embedding
#: the operator's hand-arm damping ratio: a well-damped postural response (see docs/control.md, "operator");
#: the default B_op is 2 zeta sqrt(K_op m_h)
OPERATOR_DAMPING_RATIO = 0.7


@dataclass(frozen=True)
class AblationParams:
    """The one parameter set used for all four configurations (SI units, 1-DoF along the normal)."""

    dt_s: float = 1e-3
    substeps: int = 10
    duration_s: float = 4.0
    amplitude_m: float = 0.04
    frequency_hz: float = 0.5
    operator_stiffness_n_per_m: float = 400.0
    #: 2 zeta sqrt(K_op m_h) with zeta = OPERATOR_DAMPING_RATIO: 2 * 0.7 * sqrt(400 * 2) = 39.6 N s/m
    operator_damping_n_s_per_m: float = 39.6
    master_mass_kg: float = 2.0
    kp_n_per_m: float = 200.0
    kd_n_s_per_m: float = 10.0
    slave_mass_kg: float = 3.0
    slave_kp_n_per_m: float = 2000.0
    slave_kd_n_s_per_m: float = 100.0
    scale: float = 1.0
    lambda_f: float = 0.5
    wall_n_m: float = 0.025
    wall_stiffness_n_per_m: float = 5e4
    wall_damping_n_s_per_m: float = 100.0
    control: dict = field(default_factory=lambda: ControlConfig().model_dump())


def simulate(label: str, p: AblationParams, control_overrides: dict | None = None) -> dict:
    """Run one configuration; returns its time series (arrays) and metrics."""
    from exoframe.control.impedance import impedance_torque  # compiled: loaded when a run starts, not by the CLI

    control = dict(p.control)
    control.update(control_overrides or {})
    strategy = make_strategy(CONFIGS[label], dt_s=p.dt_s, config={"control": control}
                             if CONFIGS[label] in ("virtual-compliance", "force-blend") else {})
    strategy.reset()
    inp, out = FeedbackInput(), FeedbackOutput()
    inp.jac_p[:, :3] = np.eye(3)
    kp = np.full(7, p.kp_n_per_m)
    kd = np.full(7, p.kd_n_s_per_m)
    gravity = np.zeros(7)  # exactly compensated along the normal
    tau = np.zeros(7)
    n_ticks = int(round(p.duration_s / p.dt_s))
    h = p.dt_s / p.substeps
    w = 2.0 * math.pi * p.frequency_hz
    x_h = v_h = x_r = v_r = 0.0
    f_wall_prev = 0.0
    rec = {k: np.zeros(n_ticks) for k in ("t_s", "intended_m", "master_m", "slave_m", "force_n", "alpha",
                                          "tau_ff_n", "q_d_m")}
    for k in range(n_ticks):
        t = k * p.dt_s
        # master station: sensor reading -> strategy -> eq. (16)
        inp.q_h_rad[AXIS] = inp.q_d0_rad[AXIS] = x_h
        inp.dq_h_rad_s[AXIS] = inp.dq_d0_rad_s[AXIS] = v_h
        inp.p_act_m[AXIS] = x_h
        inp.dp_act_m_s[AXIS] = v_h
        inp.f_ref_n[AXIS] = p.lambda_f * (-f_wall_prev)  # eq. (7), F_ext,r pushes the slave back
        strategy.compute(inp, out)
        impedance_torque(gravity, kp, kd, out.q_d_rad, inp.q_h_rad, out.dq_d_rad_s, inp.dq_h_rad_s,
                         out.tau_ff_nm, tau)
        tau_h = float(tau[AXIS])
        # slave command: the scaled master, sampled this tick
        x_cmd, v_cmd = p.scale * x_h, p.scale * v_h
        f_wall = 0.0
        for j in range(p.substeps):
            ts = t + j * h
            x_i = 0.5 * p.amplitude_m * (1.0 - math.cos(w * ts))
            v_i = 0.5 * p.amplitude_m * w * math.sin(w * ts)
            f_op = p.operator_stiffness_n_per_m * (x_i - x_h) + p.operator_damping_n_s_per_m * (v_i - v_h)
            v_h += h * (f_op + tau_h) / p.master_mass_kg
            x_h += h * v_h
            pen = x_r - p.wall_n_m
            f_wall = max(0.0, p.wall_stiffness_n_per_m * pen + p.wall_damping_n_s_per_m * v_r) if pen > 0 else 0.0
            f_servo = p.slave_kp_n_per_m * (x_cmd - x_r) + p.slave_kd_n_s_per_m * (v_cmd - v_r)
            v_r += h * (f_servo - f_wall) / p.slave_mass_kg
            x_r += h * v_r
        f_wall_prev = f_wall
        rec["t_s"][k] = t
        rec["intended_m"][k] = 0.5 * p.amplitude_m * (1.0 - math.cos(w * (t + p.dt_s)))
        rec["master_m"][k] = x_h
        rec["slave_m"][k] = x_r
        rec["force_n"][k] = f_wall
        rec["alpha"][k] = out.alpha
        rec["tau_ff_n"][k] = out.tau_ff_nm[AXIS]
        rec["q_d_m"][k] = out.q_d_rad[AXIS]
    rec["metrics"] = metrics(rec, p.wall_n_m, p.scale)
    rec["alpha_switches"] = int(np.count_nonzero(np.diff(rec["alpha"]) != 0))
    return rec


def metrics(rec: dict, wall_n_m: float, scale: float) -> dict:
    """Table 3's three numbers from one run's series.

    The phases are the task's, identical for every configuration: the contact phase is where the operator
    intends the slave beyond the wall (s n_i >= n_w), free space the rest; so a bounce gap inside the
    contact phase is not counted as free-space motion.
    """
    f = rec["force_n"]
    contact = scale * rec["intended_m"] >= wall_n_m
    free = ~contact
    err = rec["intended_m"] - rec["master_m"]
    slave_err = scale * rec["intended_m"] - rec["slave_m"]
    first = np.argmax(f > 0.0) if (f > 0.0).any() else 0
    impact = f[first:first + 100]  # first 100 ticks after the first touch
    return {
        "peak_force_n": float(f.max()),
        "rms_force_n": float(np.sqrt(np.mean(f[contact] ** 2))) if contact.any() else 0.0,
        "free_rms_error_m": float(np.sqrt(np.mean(err[free] ** 2))) if free.any() else 0.0,
        "_free_rms_slave_error_m": float(np.sqrt(np.mean(slave_err[free] ** 2))) if free.any() else 0.0,
        "_impact_peak_n": float(impact.max()) if impact.size else 0.0,
        "_sustained_peak_n": float(f[contact][100:].max()) if contact.sum() > 100 else 0.0,
        "_contact_ticks": int(np.count_nonzero(f > 0.0)),
    }


def run_ablation(params: AblationParams | None = None) -> tuple[dict, dict]:
    """All four configurations plus C3 with a hysteresis band; (result in the JSON shape, series by label)."""
    from exoframe.progress import over

    p = params or AblationParams()
    series = {label: simulate(label, p) for label in over(CONFIGS, "ablation")}
    band = 0.3 * p.control["f_safe_n"]
    series["C3+hyst"] = simulate("C3", p, {"hysteresis_n": band})
    result = {label: {k: v for k, v in series[label]["metrics"].items() if not k.startswith("_")}
              for label in CONFIGS}
    doc = asdict(p)
    doc["configs"] = {k: f"feedback plugin '{v}'" for k, v in CONFIGS.items()}
    doc["q_d0"] = "the master's own measured position (eq. 8: measured by the master sensor)"
    doc["p_0"] = "master position at engage (t = 0), the paper's initial pose (eq. 10)"
    doc["f_ext_delay_ticks"] = 1
    doc["c2_c3_include_force_reflection"] = True
    doc["metrics"] = {"peak_force_n": "max wall force",
                      "rms_force_n": "RMS wall force over the contact phase (ticks with s n_i >= n_w)",
                      "free_rms_error_m": "RMS of n_i - n_h (intended - master) over the free phase (s n_i < n_w)"}
    doc["integrator"] = f"semi-implicit Euler, {p.substeps} substeps per tick"
    result["params"] = doc
    return result, series


def format_table(result: dict, series: dict) -> str:
    """Table 3 as text, with the hysteresis variant and the slave-side tracking error as extra columns."""
    lines = [f"{'config':8s} {'peak F (N)':>10s} {'RMS F (N)':>10s} {'free RMS err (mm)':>18s} "
             f"{'slave err (mm)':>14s} {'impact pk (N)':>13s} {'sustained pk (N)':>16s} {'alpha switches':>14s}"]
    for label, s in series.items():
        m = s["metrics"]
        lines.append(f"{label:8s} {m['peak_force_n']:10.2f} {m['rms_force_n']:10.2f} "
                     f"{m['free_rms_error_m'] * 1e3:18.3f} {m['_free_rms_slave_error_m'] * 1e3:14.3f} "
                     f"{m['_impact_peak_n']:13.2f} {m['_sustained_peak_n']:16.2f} {s['alpha_switches']:14d}")
    c0 = result["C0"]
    lines.append("")
    for label in ("C1", "C2", "C3"):
        r = result[label]
        lines.append(f"{label} vs C0: peak {_change(r['peak_force_n'], c0['peak_force_n'])}, "
                     f"RMS force {_change(r['rms_force_n'], c0['rms_force_n'])}, "
                     f"free-space error {_change(r['free_rms_error_m'], c0['free_rms_error_m'])}")
    return "\n".join(lines)


def _change(x: float, ref: float) -> str:
    """``x`` against ``ref`` in percent; "n/a" when C0's is zero (a run too short to reach the wall)."""
    return f"{100 * (x / ref - 1):+.1f} %" if ref else "n/a (C0's is 0)"


def plot(series: dict, params: AblationParams, out_dir: Path) -> list[Path]:
    """Force and position against time, the configurations overlaid; returns the written files."""
    from exoframe.runtime.plotting import pyplot, save_figure

    plt = pyplot()
    out_dir.mkdir(parents=True, exist_ok=True)
    fig, (ax_f, ax_x) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for label, s in series.items():
        style = "--" if label == "C3+hyst" else "-"
        ax_f.plot(s["t_s"], s["force_n"], style, label=label, lw=1.2)
        ax_x.plot(s["t_s"], s["slave_m"] * 1e3, style, label=f"{label} slave", lw=1.2)
    t = series["C0"]["t_s"]
    ax_x.plot(t, series["C0"]["intended_m"] * 1e3, "k:", label="intended", lw=1.0)
    ax_x.axhline(params.wall_n_m * 1e3, color="grey", lw=0.8, label="wall n_w")
    ax_f.set_ylabel("contact force (N)")
    ax_x.set_ylabel("normal position (mm)")
    ax_x.set_xlabel("time (s)")
    ax_f.legend(loc="upper right", fontsize=8)
    ax_x.legend(loc="upper right", fontsize=7, ncol=2)
    ax_f.set_title("1-DoF normal-contact ablation (C0-C3, identical plant and parameters)")
    return [save_figure(fig, out_dir / "ablation.png", dpi=110)]



def ablation_params(duration_s: float | None = None, operator_stiffness_n_per_m: float | None = None) -> AblationParams:
    """The default :class:`AblationParams` with the run's length (s) and the operator's stiffness K_op (N/m).

    A stiffer hand is also more damped: B_op = 2 zeta sqrt(K_op m_h) with zeta = ``OPERATOR_DAMPING_RATIO``,
    the default's damping ratio. None keeps a default.
    """
    changes: dict = {}
    if duration_s is not None:
        changes["duration_s"] = duration_s
    if operator_stiffness_n_per_m is not None:
        base = AblationParams()
        changes["operator_stiffness_n_per_m"] = operator_stiffness_n_per_m
        changes["operator_damping_n_s_per_m"] = 2.0 * OPERATOR_DAMPING_RATIO * math.sqrt(
            operator_stiffness_n_per_m * base.master_mass_kg)
    return AblationParams(**changes)
