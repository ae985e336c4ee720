"""The gravity-compensation experiment (paper Fig. 9): G(q) per joint along the figure-eight motion.

The operator's hand draws the figure-eight in front of the body (the same :class:`FigureEight` the
simulated master uses); the exo's joint angles follow it by position IK on the operator's model (sized to
the profile's arm lengths); at each sample the Lagrangian gravity torque G(q) of eq. (1)-(3) is the
compensation torque each motor has to deliver. Each joint's peak |G| is compared with its motor's rated
and peak torque and with 80 % of the profile's physiological maximum (the paper's torque-safety rule).

Outputs (in ``--out DIR``): ``gravity.json`` (peaks and margins per joint) and ``gravity.png`` (Fig. 9).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from exoframe.exo.geometry import JOINT_NAMES, MOTOR_PEAK_NM, MOTOR_RATED_NM

#: the paper's torque-safety rule: at most 80 % of the physiological maximum
PHYSIOLOGICAL_FRACTION = 0.8


@dataclass(frozen=True)
class GravityParams:
    """The hand's figure-eight (width m, frequency Hz, plane, ramp-in s) and the sampling (duration s, rate Hz)."""

    duration_s: float = 8.0
    rate_hz: float = 200.0
    width_m: float = 0.25
    freq_hz: float = 0.25
    plane: str = "yz"
    ramp_s: float = 1.0


def run_gravity_experiment(profile, params: GravityParams | None = None) -> tuple[dict, dict]:
    """(result JSON dict, series {t_s, q_rad, gravity_nm, ee_pos_m, ik_ok}) for ``profile``."""
    from exoframe.exo.figure_eight import FigureEight
    from exoframe.exo.model import ExoModel

    p = params or GravityParams()
    if not (p.duration_s > 0 and p.rate_hz > 0):
        raise ValueError(f"duration {p.duration_s} s and rate {p.rate_hz} Hz must be > 0")
    exo = ExoModel(profile.arm.upper_arm_mm, profile.arm.forearm_mm)
    exo.update(exo.home_q_rad)
    path = FigureEight(exo.ee_pos_m.copy(), p.width_m, p.freq_hz, p.plane, p.ramp_s)
    n = int(round(p.duration_s * p.rate_hz)) + 1
    t = np.arange(n) / p.rate_hz
    qs, gs, ee = np.zeros((n, 7)), np.zeros((n, 7)), np.zeros((n, 3))
    ok = np.zeros(n, dtype=bool)
    pos, vel, q = np.zeros(3), np.zeros(3), exo.home_q_rad.copy()
    for i, ti in enumerate(t):
        path.sample(float(ti), pos, vel)
        ok[i] = exo.ik_position(pos, q, q, iters=30, tol_m=1e-5)
        exo.update(q)
        qs[i], gs[i], ee[i] = q, exo.gravity_nm, exo.ee_pos_m
    physio = np.asarray(profile.limits.physiological_max_nm) * PHYSIOLOGICAL_FRACTION
    peak = np.abs(gs).max(axis=0)
    joints = {}
    for k, name in enumerate(JOINT_NAMES):
        joints[name] = {
            "peak_abs_gravity_nm": float(peak[k]),
            "at_t_s": float(t[np.argmax(np.abs(gs[:, k]))]),
            "motor_rated_nm": MOTOR_RATED_NM[k], "motor_peak_nm": MOTOR_PEAK_NM[k],
            "physiological_80pct_nm": float(physio[k]),
            "margin_to_rated_nm": float(MOTOR_RATED_NM[k] - peak[k]),
            "margin_to_peak_nm": float(MOTOR_PEAK_NM[k] - peak[k]),
            "margin_to_physiological_80pct_nm": float(physio[k] - peak[k]),
        }
    result = {
        "experiment": "gravity", "profile": profile.name,
        "upper_arm_mm": profile.arm.upper_arm_mm, "forearm_mm": profile.arm.forearm_mm,
        "params": asdict(p), "samples": n, "ik_converged_fraction": float(ok.mean()),
        "max_tracking_error_m": float(_tracking_error(path, t, ee)),
        "within_rated": bool(np.all(peak <= np.asarray(MOTOR_RATED_NM))),
        "within_physiological_80pct": bool(np.all(peak <= physio)),
        "joints": joints,
    }
    return result, {"t_s": t, "q_rad": qs, "gravity_nm": gs, "ee_pos_m": ee, "ik_ok": ok, "physio_80_nm": physio}


def _tracking_error(path, t, ee) -> float:
    pos, vel = np.zeros(3), np.zeros(3)
    worst = 0.0
    for ti, e in zip(t, ee):
        path.sample(float(ti), pos, vel)
        worst = max(worst, float(np.linalg.norm(e - pos)))
    return worst


def plot(series: dict, result: dict, out_dir) -> Path:
    """Fig. 9: G(q) per joint over time with rated / peak motor torque and the 80 % physiological limit."""
    from exoframe.runtime.plotting import pyplot, save_figure

    plt = pyplot()
    t, g = series["t_s"], series["gravity_nm"]
    fig, axes = plt.subplots(4, 2, figsize=(10, 10), sharex=True)
    for k, (name, ax) in enumerate(zip(JOINT_NAMES, axes.ravel())):
        ax.plot(t, g[:, k], "b-", lw=1.2, label="G(q)")
        for lim, style, lab in ((MOTOR_RATED_NM[k], "g--", "rated"), (MOTOR_PEAK_NM[k], "r--", "motor peak"),
                                (series["physio_80_nm"][k], "m:", "80 % physiological")):
            ax.axhline(lim, color=style[0], ls=style[1:], lw=1, label=lab)
            ax.axhline(-lim, color=style[0], ls=style[1:], lw=1)
        peak = result["joints"][name]["peak_abs_gravity_nm"]
        # symmetric-log axis: the small G(q) stays readable next to limits that are 10x larger
        ax.set_yscale("symlog", linthresh=0.5)
        top = 1.3 * max(MOTOR_PEAK_NM[k], series["physio_80_nm"][k], peak)
        ax.set_ylim(-top, top)
        ax.set_title(f"{name}: peak |G| {peak:.2f} N m (rated {MOTOR_RATED_NM[k]:g}, 80 % phys. "
                     f"{series['physio_80_nm'][k]:.1f})", fontsize=9)
        ax.set_ylabel("N m")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="upper right")
    axes.ravel()[-1].remove()
    ax = fig.add_subplot(4, 2, 8)
    ax.plot(series["ee_pos_m"][:, 1], series["ee_pos_m"][:, 2], "k-")
    ax.set_title("hand path (y-z, m)", fontsize=9)
    ax.set_xlabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    axes[-1, 0].set_xlabel("t (s)")
    axes[-2, 1].set_xlabel("t (s)")
    axes[-2, 1].xaxis.set_tick_params(labelbottom=True)
    fig.suptitle(f"Gravity-compensation torque along the figure-eight — {result['profile']} "
                 f"({result['upper_arm_mm']:g} / {result['forearm_mm']:g} mm)")
    return save_figure(fig, Path(out_dir) / "gravity.png", dpi=110)

