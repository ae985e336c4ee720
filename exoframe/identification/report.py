"""The dynamics calibration's report: report.md, its plots and the JSON summary."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from exoframe.exo.geometry import JOINT_NAMES
from exoframe.runtime.plotting import pyplot, save_figure


def summary(res, true_device=None, drift_s: float | None = None) -> dict:
    """The JSON a script judges a device by: held-out residuals, friction error, drift, conditioning."""
    out = {
        "device_id": res.device_id,
        "heldout_rms_residual_nm": {k: res.heldout_rms(k) for k in res.heldout_pred},
        "heldout_rms_residual_per_joint_nm": {
            k: np.sqrt(np.mean((res.heldout_tau - p) ** 2, axis=0)).tolist() for k, p in res.heldout_pred.items()},
        "condition_number": res.fit.condition_number,
        "base_parameter_count": res.fit.base.rank,
        "train_rms_residual_nm": res.fit.train_rms_nm,
        "coulomb_nm": res.coulomb_nm.tolist(),
        "viscous_nm_s": res.viscous_nm_s.tolist(),
        "drift_m": dict(res.drift_m),
        "drift_s": drift_s,
        "friction_rel_error_max": None,
        "session_s": res.session_s,
    }
    if true_device is not None:
        out["friction_rel_error"] = friction_errors(res, true_device)
        out["friction_rel_error_max"] = max(max(v) for v in out["friction_rel_error"].values())
        out["true_coulomb_nm"] = true_device.coulomb_nm.tolist()
        out["true_viscous_nm_s"] = true_device.viscous_nm_s.tolist()
    return out


def friction_errors(res, true_device) -> dict:
    """Per joint, the relative error of the identified friction torque c + b v against the device's at each
    swept speed: {"<joint>": [err at v1, err at v2, ...]}."""
    out = {}
    for j, pts in res.sweeps.items():
        errs = []
        for v, _ in pts:
            f_true = true_device.coulomb_nm[j] + true_device.viscous_nm_s[j] * v
            f_id = res.coulomb_nm[j] + res.viscous_nm_s[j] * v
            errs.append(float(abs(f_id - f_true) / f_true))
        out[JOINT_NAMES[j]] = errs
    return out


def plot_residuals(res, path) -> Path:
    """Held-out residual torque per joint (RMS over the poses), one bar per model; and per pose."""
    plt = pyplot()
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(8, 7))
    models = list(res.heldout_pred)
    x = np.arange(7)
    w = 0.8 / len(models)
    for i, k in enumerate(models):
        rms = np.sqrt(np.mean((res.heldout_tau - res.heldout_pred[k]) ** 2, axis=0))
        ax.bar(x + (i - (len(models) - 1) / 2) * w, rms, w, label=f"{k} (all joints {res.heldout_rms(k):.3g} N m)")
    ax.set_xticks(x, [n.replace("_", "\n") for n in JOINT_NAMES], fontsize=7)
    ax.set_ylabel("RMS residual torque (N m)")
    ax.set_yscale("log")
    ax.set_title(f"Held-out poses ({len(res.heldout_q)}): measured - model gravity torque")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    for k in models:
        r = res.heldout_tau - res.heldout_pred[k]
        ax2.plot(np.abs(r).max(axis=1), "o-", ms=3, label=k)
    ax2.set_xlabel("held-out pose")
    ax2.set_ylabel("max |residual| over joints (N m)")
    ax2.set_yscale("log")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    return save_figure(fig, path, 110)


def plot_drift(res, kin_exo, dt_s: float, path) -> Path:
    """Hand displacement from the release pose over the hands-off window, per model."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    for k, qs in res.drift_q.items():
        kin_exo.update(qs[0].copy())
        p0 = kin_exo.ee_pos_m.copy()
        step = max(1, len(qs) // 500)
        d = []
        for q in qs[::step]:
            kin_exo.update(q.copy())
            d.append(np.linalg.norm(kin_exo.ee_pos_m - p0))
        ax.plot(np.arange(len(d)) * step * dt_s, np.array(d) * 1000.0, label=f"{k}: {res.drift_m[k] * 1000:.1f} mm")
    ax.set_xlabel("time since hands off (s)")
    ax.set_ylabel("hand drift (mm)")
    ax.set_title("Hands off, gravity compensation only")
    ax.legend()
    ax.grid(alpha=0.3)
    return save_figure(fig, path, 110)


def write_report(res, summ: dict, out_dir, cal_path, plots: dict) -> Path:
    """report.md in ``out_dir``: the numbers, the tables and the plots."""
    out_dir = Path(out_dir)
    lines = [f"# Dynamics calibration of {res.device_id}", "",
             f"- date {res.date}; arm lengths {res.upper_arm_mm:g} / {res.forearm_mm:g} mm; session time "
             f"{res.session_s:.1f} s",
             f"- calibration file: `{cal_path}`",
             f"- poses: {len(res.train_q)} training (chosen to minimise the condition number of the stacked base "
             f"regressor: {res.fit.condition_number:.3g}), {len(res.heldout_q)} held out (random, same envelope)",
             f"- base parameters: {res.fit.base.rank} of 36 (mass and first moments of 9 bodies); training RMS "
             f"residual {res.fit.train_rms_nm:.4f} N m", "",
             "## Held-out poses: RMS of measured - model torque, N m", "",
             "| model | all | " + " | ".join(JOINT_NAMES) + " |", "|---" * 9 + "|"]
    for k, per in summ["heldout_rms_residual_per_joint_nm"].items():
        lines.append(f"| {k} | {summ['heldout_rms_residual_nm'][k]:.4f} | " + " | ".join(f"{x:.4f}" for x in per)
                     + " |")
    lines += ["", f"![residuals]({Path(plots['residuals']).name})", "",
              "## Friction (sweeps there and back at constant speed)", "",
              "| joint | Coulomb N m | viscous N m s/rad | "
              + ("device Coulomb | device viscous | rel. error of c + b v at the speeds |" if "true_coulomb_nm" in summ
                 else "|"),
              "|---|---|---|" + ("---|---|---|" if "true_coulomb_nm" in summ else "")]
    for j, name in enumerate(JOINT_NAMES):
        row = f"| {name} | {res.coulomb_nm[j]:.4f} | {res.viscous_nm_s[j]:.4f} |"
        if "true_coulomb_nm" in summ:
            errs = ", ".join(f"{e:.1%}" for e in summ["friction_rel_error"][name])
            row += f" {summ['true_coulomb_nm'][j]:.4f} | {summ['true_viscous_nm_s'][j]:.4f} | {errs} |"
        lines.append(row)
    lines += ["", "## Hands off (gravity compensation only, 10 s)", "",
              "| model | hand drift mm |", "|---|---|"]
    lines += [f"| {k} | {v * 1000:.2f} |" for k, v in res.drift_m.items()]
    lines += ["", f"![drift]({Path(plots['drift']).name})", ""]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path
