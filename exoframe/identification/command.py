"""``exoframe calibrate dynamics``: open the device, run the calibration, write the file and the report."""

from __future__ import annotations

import json
import sys
import uuid
from pathlib import Path

DEVICES = ("aimech-sim", "aimech")
#: the calibration's tick, s (the AIMech's control period)
DT_S = 0.002


def add_parser(sub) -> None:
    """Add ``dynamics`` to the ``exoframe calibrate`` actions."""
    d = sub.add_parser("dynamics", help="identify the exoskeleton's own gravity and friction (device calibration)")
    d.add_argument("--device", required=True, choices=DEVICES,
                   help="aimech-sim: the AIMech driver against its motor simulator (an as-built device of "
                        "--device-seed); aimech: the hardware, through the profile's master config")
    d.add_argument("--device-seed", type=int, default=None,
                   help="simulated device's seed (default: the profile's [device] seed, else 0)")
    d.add_argument("--profile", default=None,
                   help="profile name or .toml path: arm lengths and device; the calibration file is referenced "
                        "from it (written)")
    d.add_argument("--profiles-dir", default=None)
    d.add_argument("--out", required=True, help="output directory (calibration file, report.md, plots)")
    d.add_argument("--train-poses", type=int, default=None, help="training poses (default 14)")
    d.add_argument("--true-drift", action="store_true",
                   help="aimech-sim: also the hands-off drift under the device's true model (10.6 s more; the "
                        "held-out residuals always include it)")
    d.add_argument("--json", action="store_true", help="print the summary as JSON")
    d.set_defaults(func=cmd_dynamics)


def _sim_master(profile, seed: int):
    from exoframe.exo.model import ExoModel
    from exoframe.kinds.master import MasterContext
    from exoframe.profile import update_profile
    from exoframe.registry import load_plugin, make_config

    # the AIMech master through the plugin registry (the core never imports a plugin's package by name)
    cls = load_plugin("masters", "aimech")
    tag = uuid.uuid4().hex[:8]  # private virtual channels: never another process's bus
    cfg = make_config("masters", cls, {
        "simulate": True, "reply_timeout_s": 0.2, "request_timeout_s": 1.0, "motor_can_timeout_s": 2.0,
        "scan_ids": [1, 12], "simulator": {"operator": "none", "process": False},
        "buses": [{"name": "rs", "interface": "virtual", "channel": f"cal-rs-{tag}"},
                  {"name": "dm", "interface": "virtual", "channel": f"cal-dm-{tag}"}]})
    prof = update_profile(profile, device={**profile.device.model_dump(mode="json"), "seed": seed})
    exo = ExoModel(prof.arm.upper_arm_mm, prof.arm.forearm_mm)
    return cls(cfg, MasterContext(profile=prof, dt_s=DT_S, exo=exo)), prof


def _hw_master(profile):
    from exoframe.exo.model import ExoModel
    from exoframe.kinds.master import MasterContext
    from exoframe.registry import load_plugin, make_config

    pc = profile.plugins.master
    if pc.name != "aimech":
        raise SystemExit(f"error: --device aimech needs a profile whose master is 'aimech', not {pc.name!r}")
    cls = load_plugin("masters", "aimech")
    cfg = make_config("masters", cls, pc.config)
    return cls(cfg, MasterContext(profile=profile, dt_s=DT_S,
                                  exo=ExoModel(profile.arm.upper_arm_mm, profile.arm.forearm_mm)))


def _guide(label: str, q_rad, rig) -> None:
    """Hardware: show the next pose (degrees) and wait for the operator's Enter before the motors move there,
    the rig ticking meanwhile (holding the last pose: the motors' own CAN timeout must not fire)."""
    import math
    import select

    deg = ", ".join(f"{math.degrees(x):.0f}" for x in q_rad)
    print(f"{label}: joints [{deg}] deg; clear the arm's path and press Enter", file=sys.stderr)
    while not select.select([sys.stdin], [], [], 0.0)[0]:
        rig.run(0.02)
    sys.stdin.readline()


def cmd_dynamics(args) -> int:
    """Run the calibration; exit 0 on success, 1 when refused (degenerate poses, a fault), 2 on bad input."""
    from exoframe.exo.model import ExoModel
    from exoframe.identification import calfile, report
    from exoframe.identification.procedure import CalibrationError, Plan, calibrate, prepare
    from exoframe.identification.rig import Rig
    from exoframe.profile import ProfileError, load_profile, new_profile, resolve_profile_path

    try:
        prof = load_profile(args.profile, args.profiles_dir) if args.profile else new_profile("calibration", 339.0,
                                                                                              256.0)
    except ProfileError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if args.device_seed is not None and args.device_seed < 0:
        print(f"error: --device-seed {args.device_seed}: allowed a non-negative integer", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plan = Plan() if args.train_poses is None else Plan(n_train=args.train_poses)
    true_exo = true_dev = None
    if args.device == "aimech-sim":
        seed = args.device_seed if args.device_seed is not None else (prof.device.seed or 0)
        master, prof = _sim_master(prof, seed)
        true_dev = prof.device.as_built()
        true_exo = ExoModel(prof.arm.upper_arm_mm, prof.arm.forearm_mm, inertias=true_dev.inertias())
    else:
        master = _hw_master(prof)
    device_id = prof.device.device_id()
    nominal = ExoModel(prof.arm.upper_arm_mm, prof.arm.forearm_mm)
    progress = None if args.json else (lambda msg: print(f"  {msg}", file=sys.stderr))
    if not args.json:
        print(f"calibrating {device_id}: about {plan.seconds(3 if args.true_drift else 2):.0f} s of session time",
              file=sys.stderr)
    try:
        prepared = prepare(nominal, plan)  # before the motors are enabled
        master.start()
        try:
            res = calibrate(Rig(master, ExoModel(prof.arm.upper_arm_mm, prof.arm.forearm_mm), DT_S), nominal,
                            device_id, plan, true_exo=true_exo, progress=progress, prepared=prepared,
                            guide=None if args.device == "aimech-sim" else _guide, true_drift=args.true_drift)
        finally:
            master.close()
    except (CalibrationError, RuntimeError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    cal = calfile.from_result(res)
    cal_path = calfile.save_calibration(cal, out / "device-calibration.json").resolve()
    summ = report.summary(res, true_dev, plan.drift_s)
    plots = {"residuals": report.plot_residuals(res, out / "heldout_residuals.png"),
             "drift": report.plot_drift(res, ExoModel(prof.arm.upper_arm_mm, prof.arm.forearm_mm), DT_S,
                                        out / "hands_off_drift.png")}
    rep = report.write_report(res, summ, out, cal_path, plots)
    summ["calibration_file"] = str(cal_path)
    summ["report"] = str(rep)
    (out / "summary.json").write_text(json.dumps(summ, indent=1) + "\n", encoding="utf-8")
    if args.profile:  # the device's calibration, referenced from the operator's profile
        from exoframe.profile import save_profile, update_profile

        path = resolve_profile_path(args.profile, args.profiles_dir)
        saved = update_profile(load_profile(path), device={**prof.device.model_dump(mode="json"),
                                                           "calibration": str(cal_path)})
        save_profile(saved, path)
        summ["profile"] = str(path)
    if args.json:
        print(json.dumps(summ))
    else:
        h = summ["heldout_rms_residual_nm"]
        print(f"held-out RMS residual: nominal {h['nominal']:.4f} N m, identified {h['identified']:.4f} N m; "
              f"condition number {summ['condition_number']:.3g}; drift over {plan.drift_s:g} s: "
              + ", ".join(f"{k} {v * 1000:.1f} mm" for k, v in summ["drift_m"].items()))
        if summ["friction_rel_error_max"] is not None:
            print(f"friction: largest relative error {summ['friction_rel_error_max']:.1%}")
        print(f"calibration: {cal_path}\nreport: {rep}")
    return 0
