"""The dynamics calibration: poses, holds, the base-parameter fit, friction sweeps, held-out check, drift.

:func:`calibrate` runs it on a :class:`~exoframe.identification.rig.Rig` (any master device) and returns a
:class:`CalibrationResult`; :func:`identify` is the fit alone (tested on exact data). Every duration below
is session time (the device's ticks x dt); :func:`plan_seconds` adds them up.
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass, field

import numpy as np

from exoframe.exceptions import ExoframeError
from exoframe.identification.base_params import BaseSet, base_set, condition_number
from exoframe.identification.friction_fit import fit_coulomb_viscous, half_difference
from exoframe.identification.poses import envelope_poses, well_conditioned_poses
from exoframe.identification.regressor import StaticRegressor, inertias_from_parameters, parameters_of


class CalibrationError(ExoframeError, ValueError):
    """A calibration that cannot be used (degenerate poses, a fault, a bad fit); the message says why."""


@dataclass(frozen=True)
class Plan:
    """What the calibration does, session seconds: stated so a run's length is known before it starts."""

    n_train: int = 12
    n_heldout: int = 20
    start_s: float = 1.0                  # the driver's torque ramp-in, held still
    move_s: float = 0.3                   # quintic move between poses
    settle_s: float = 0.35                # hold before averaging (the dither eases in over its first half)
    cycles: int = 2                       # dither cycles averaged
    dither_hz: float = 3.0
    dither_rad: tuple = (0.012, 0.012, 0.012, 0.012, 0.03, 0.03, 0.03)
    sweep_half_rad: float = 0.08          # each joint sweeps home +- this
    sweep_speeds_rad_s: tuple = (0.15, 0.3)   # the wrist's
    #: the shoulder's and elbow's (joints 1-4): slower, their heavier closed loop needs longer at speed
    sweep_speeds_proximal_rad_s: tuple = (0.1, 0.2)
    sweep_accel_s: float = 0.15           # the speed eases up (and down) over this
    sweep_skip_s: float = 0.1             # not sampled after the easing
    drift_s: float = 10.0                 # hands off
    drift_settle_s: float = 0.3
    max_condition_number: float = 100.0   # refuse a pose set whose cond(W_b) is above this
    seed: int = 0                         # the pose draw's seed

    def seconds(self, n_models: int = 2) -> float:
        """Session time of a whole calibration with ``n_models`` hands-off drift runs, s (each hold's extra
        cycle, when its transient asks for one, comes on top)."""
        hold = self.move_s + self.settle_s + self.cycles / self.dither_hz
        def sweep(speeds):
            return sum(2 * (2 * self.sweep_half_rad / v + self.sweep_accel_s) for v in speeds) + 0.6

        sweeps = 4 * sweep(self.sweep_speeds_proximal_rad_s) + 3 * sweep(self.sweep_speeds_rad_s)
        return (self.start_s + 0.5 + (self.n_train + self.n_heldout) * hold + 0.5 + sweeps
                + n_models * (self.drift_s + self.drift_settle_s + 0.3) + 0.3)


@dataclass
class Fit:
    """The identified gravity model: base set, base parameters, a full parameter vector with them."""

    base: BaseSet
    theta_b: np.ndarray
    theta: np.ndarray
    condition_number: float
    train_rms_nm: float


@dataclass
class CalibrationResult:
    """Everything a calibration produced (what the calibration file stores and the report shows)."""

    device_id: str
    date: str
    upper_arm_mm: float
    forearm_mm: float
    fit: Fit
    coulomb_nm: np.ndarray
    viscous_nm_s: np.ndarray
    train_q: np.ndarray
    train_tau: np.ndarray
    heldout_q: np.ndarray
    heldout_tau: np.ndarray
    heldout_pred: dict = field(default_factory=dict)     # {model: (20, 7) predicted torque}
    sweeps: dict = field(default_factory=dict)           # {joint: [(speed, friction), ...]}
    drift_m: dict = field(default_factory=dict)          # {model: m}
    drift_q: dict = field(default_factory=dict)          # {model: (ticks, 7)}
    session_s: float = 0.0

    def heldout_rms(self, model: str) -> float:
        """RMS over the held-out poses and joints of measured - predicted torque, N m."""
        r = self.heldout_tau - self.heldout_pred[model]
        return float(np.sqrt(np.mean(r ** 2)))


def scale_of(theta_nominal) -> np.ndarray:
    """Per-parameter scale for the min-norm lift: a body's mass, and its mass x 5 cm for first moments."""
    th = np.asarray(theta_nominal, dtype=float)
    out = np.empty_like(th)
    for k in range(0, len(th), 4):
        out[k] = th[k]
        out[k + 1:k + 4] = 0.05 * th[k]
    return out


def identify(regressor: StaticRegressor, base: BaseSet, y_blocks, tau, theta_nominal,
             max_condition_number: float = np.inf) -> Fit:
    """Least squares of the base parameters on the stacked, averaged regressor blocks ``y_blocks`` (N, 7, n)
    and torques ``tau`` (N, 7). A pose set whose cond(W_b) exceeds ``max_condition_number`` is refused."""
    w = np.vstack(list(y_blocks))
    t = np.asarray(tau, dtype=float).reshape(-1)
    w_b = base.columns(w)
    cond = condition_number(w_b)
    if not cond <= max_condition_number:
        raise CalibrationError(f"degenerate pose set: the stacked base regressor's condition number is {cond:.4g} "
                               f"(allowed at most {max_condition_number:g}); choose poses that differ")
    theta_b, *_ = np.linalg.lstsq(w_b, t, rcond=None)
    theta = base.lift(theta_b, theta_nominal, scale_of(theta_nominal))
    rms = float(np.sqrt(np.mean((w_b @ theta_b - t) ** 2)))
    return Fit(base, theta_b, theta, cond, rms)


def structural_base(exo, regressor: StaticRegressor, seed: int = 12345) -> BaseSet:
    """The model's base set, from 100 random envelope poses (structural: it does not depend on the data)."""
    qs = envelope_poses(exo, 100, np.random.default_rng(seed))
    return base_set(regressor.stack(qs))


@dataclass
class Prepared:
    """The poses and the base set, computed before the device is enabled (a motor's own CAN timeout would
    stop it while the host thinks)."""

    regressor: StaticRegressor
    base: BaseSet
    train: np.ndarray
    heldout: np.ndarray
    condition_number: float


def prepare(nominal_exo, plan: Plan = Plan(), poses=None) -> Prepared:
    """Choose the training poses (or check ``poses`` (N, 7)) and draw the held-out ones. A pose set whose
    cond(W_b) exceeds ``plan.max_condition_number`` is refused (:class:`CalibrationError`) before anything
    moves."""
    reg = StaticRegressor(nominal_exo)
    base = structural_base(nominal_exo, reg)
    rng = np.random.default_rng(plan.seed)
    train = (well_conditioned_poses(nominal_exo, reg, base, plan.n_train, rng) if poses is None
             else np.asarray(poses, dtype=float))
    cond = condition_number(base.columns(reg.stack(train)))
    if not cond <= plan.max_condition_number:
        raise CalibrationError(f"degenerate pose set: the stacked base regressor's condition number is {cond:.4g} "
                               f"(allowed at most {plan.max_condition_number:g}); choose poses that differ")
    return Prepared(reg, base, train, envelope_poses(nominal_exo, plan.n_heldout, rng), cond)


def calibrate(rig, nominal_exo, device_id: str, plan: Plan = Plan(), true_exo=None, progress=None,
              prepared: Prepared | None = None, guide=None, true_drift: bool = False) -> CalibrationResult:
    """Run the calibration on ``rig`` (a started device); ``true_exo`` (simulation only) adds the true model
    to the comparisons; ``prepared``: from :func:`prepare` (computed here when None). ``guide(label, q_rad, rig)``,
    on hardware, is called before each pose (the wearer or an assistant is shown the pose and confirms; the
    rig then drives it); None in simulation. ``true_drift``: the hands-off drift of ``true_exo`` too (+10.6 s)."""
    from exoframe.exo.model import ExoModel

    say = progress or (lambda msg: None)
    pr = prepared if prepared is not None else prepare(nominal_exo, plan)
    reg, base, train, heldout = pr.regressor, pr.base, pr.train, pr.heldout
    theta_nom = parameters_of(nominal_exo.full_model)

    home = nominal_exo.home_q_rad.copy()
    rig.start(plan.start_s)
    rig.move_to(home, 0.5)

    def hold_all(qs, label):
        taus, ys, qms = [], [], []
        for i, q in enumerate(qs):
            say(f"{label} pose {i + 1}/{len(qs)}")
            if guide is not None:
                guide(f"{label} pose {i + 1}/{len(qs)}", q, rig)
            rig.move_to(q, plan.move_s)
            tau, y, qm = rig.hold(q, plan.settle_s, plan.cycles, plan.dither_rad, plan.dither_hz, reg)
            taus.append(tau)
            ys.append(y)
            qms.append(qm)
        return np.array(taus), np.array(ys), np.array(qms)

    t_tr, y_tr, q_tr = hold_all(train, "training")
    fit = identify(reg, base, y_tr, t_tr, theta_nom, plan.max_condition_number)
    t_ho, y_ho, q_ho = hold_all(heldout, "held-out")
    preds = {"nominal": y_ho @ theta_nom, "identified": y_ho @ fit.theta}
    if true_exo is not None:
        preds["true"] = y_ho @ parameters_of(true_exo.full_model)

    identified_exo = ExoModel(nominal_exo.upper_arm_mm, nominal_exo.forearm_mm,
                              inertias=inertias_from_parameters(fit.theta, nominal_exo.full_model))
    # friction: each joint swept home +- a stretch, both ways, at each speed; the others held at home; the
    # identified G taken off each sample (the half difference then removes what is left)
    rig.move_to(home, 0.5)
    rig_exo, rig.exo = rig.exo, identified_exo  # the held joints' gravity fed forward (see Rig.sweep)
    coulomb, viscous, sweeps = np.zeros(7), np.zeros(7), {}
    a = plan.sweep_half_rad
    for j in range(7):
        say(f"friction sweep, joint {j + 1}/7")
        start = home.copy()
        start[j] -= a
        rig.move_to(start, 0.3)
        pts = []
        for v in (plan.sweep_speeds_proximal_rad_s if j < 4 else plan.sweep_speeds_rad_s):
            fwd = rig.sweep(j, home[j] - a, home[j] + a, v, plan.sweep_accel_s, plan.sweep_skip_s, identified_exo)
            bwd = rig.sweep(j, home[j] + a, home[j] - a, v, plan.sweep_accel_s, plan.sweep_skip_s, identified_exo)
            pts.append(half_difference(fwd, bwd)[::-1])  # (speed, friction)
        sweeps[j] = pts
        coulomb[j], viscous[j] = fit_coulomb_viscous([p[0] for p in pts], [p[1] for p in pts])
        rig.move_to(home, 0.3)
    rig.exo = rig_exo

    models = {"nominal": nominal_exo, "identified": identified_exo}
    if true_exo is not None and true_drift:
        models["true"] = true_exo
    drift_m, drift_q = {}, {}
    kin = ExoModel(nominal_exo.upper_arm_mm, nominal_exo.forearm_mm)
    for name, ex in models.items():
        say(f"hands-off drift, {name} model")
        rig.move_to(home, 0.3)
        rig.run(plan.drift_settle_s)
        qs = rig.hands_off(ex, plan.drift_s)
        kin.update(qs[0].copy())
        p0 = kin.ee_pos_m.copy()
        kin.update(qs[-1].copy())
        drift_m[name] = float(np.linalg.norm(kin.ee_pos_m - p0))
        drift_q[name] = qs
    rig.move_to(home, 0.3)
    return CalibrationResult(device_id, _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
                             nominal_exo.upper_arm_mm, nominal_exo.forearm_mm, fit, coulomb, viscous,
                             q_tr, t_tr, q_ho, t_ho, preds, sweeps, drift_m, drift_q, rig.t)
