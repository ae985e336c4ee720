"""``exoframe calibrate arm-length|repeatability``: the sliding-rheostat calibration tools (paper Fig. 10)."""

from __future__ import annotations

import json
import sys
from pathlib import Path


def add_parser(subparsers) -> None:
    """Add ``exoframe calibrate arm-length|repeatability``."""
    from exoframe.calibration.rheostat import ONE_MINUS_R2_FLOOR, PAPER_ONE_MINUS_R2, PAPER_SSR_MM2

    p = subparsers.add_parser("calibrate", help="arm-length sensor calibration and repeatability (Fig. 10); the "
                                                "exoskeleton's gravity and friction (dynamics)")
    sub = p.add_subparsers(dest="calibrate_cmd", metavar="ACTION")
    a = sub.add_parser("arm-length", help="fit L = a V + b to a rheostat calibration CSV and store it in a profile")
    a.add_argument("--data", required=True, help="CSV with header voltage_v,length_mm")
    a.add_argument("--segment", required=True, choices=("upper", "forearm"))
    a.add_argument("--profile", default=None, help="profile name or .toml path to store the fit in (omit: fit only)")
    a.add_argument("--profiles-dir", default=None)
    a.add_argument("--max-one-minus-r2", type=float, default=ONE_MINUS_R2_FLOOR,
                   help=f"refuse a fit with 1 - R^2 above this (default {ONE_MINUS_R2_FLOOR:g}: R^2 below 0.999 is "
                        f"unusable; the paper reports < {PAPER_ONE_MINUS_R2:g})")
    a.add_argument("--max-ssr-mm2", type=float, default=None,
                   help=f"refuse a fit whose sum of squared residuals is above this, mm^2 (default: no limit; the "
                        f"paper reports < {PAPER_SSR_MM2:g}, which a lab may require)")
    a.add_argument("--min-points", type=int, default=5)
    a.add_argument("--min-span-v", type=float, default=0.5, help="minimum voltage span, V")
    a.add_argument("--plot", default=None, help="Fig. 10a output (default: next to the data, <data>_fit.png)")
    a.add_argument("--no-plot", action="store_true")
    a.add_argument("--json", action="store_true")
    a.set_defaults(func=cmd_arm_length)
    r = sub.add_parser("repeatability", help="length deviation over repeated wearings against the first")
    r.add_argument("--data", required=True, help="CSV with header wearing,upper_arm_mm,forearm_mm")
    r.add_argument("--bound-mm", type=float, default=2.5, help="flag |dL| above this, mm (2.5)")
    r.add_argument("--plot", default=None, help="Fig. 10b output (default: <data>_repeatability.png)")
    r.add_argument("--no-plot", action="store_true")
    r.add_argument("--json", action="store_true")
    r.set_defaults(func=cmd_repeatability)
    from exoframe.identification.command import add_parser as add_dynamics

    add_dynamics(sub)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def cmd_arm_length(args) -> int:
    """``exoframe calibrate arm-length``: fit L = a V + b, check it, store it in a named profile; exit code."""
    from exoframe.calibration.plots import plot_calibration
    from exoframe.calibration.rheostat import (
        CalibrationError,
        FitThresholds,
        check_fit,
        fit_rheostat,
        load_calibration_csv,
    )

    th = FitThresholds(args.max_one_minus_r2, args.max_ssr_mm2, args.min_points, args.min_span_v)
    try:
        v, L = load_calibration_csv(args.data)
        fit = fit_rheostat(v, L, th)
        plot = None
        if not args.no_plot:  # drawn before the check: a refused fit's residual plot shows why
            default_png = Path(args.data).with_name(Path(args.data).stem + "_fit.png")
            plot = plot_calibration(fit, v, L, args.plot or default_png, args.segment)
        check_fit(fit, th)
    except CalibrationError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    stored = None
    if args.profile:
        from exoframe.calibration.store import store_fit
        from exoframe.profile import ProfileError, resolve_profile_path

        try:
            store_fit(args.profile, args.segment, fit, directory=args.profiles_dir)
        except ProfileError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        stored = str(resolve_profile_path(args.profile, args.profiles_dir, shipped=False))
    if args.json:
        print(json.dumps(fit.as_json(args.segment)))
    else:
        print(f"{args.segment}: L = {fit.slope_mm_per_v:.6f} mm/V * V + {fit.intercept_mm:.4f} mm  "
              f"(n = {fit.n}, R^2 = {fit.r2:.8f}, SSR = {fit.ssr_mm2:.3g} mm^2, max |res| = "
              f"{fit.max_residual_mm:.3g} mm)")
        cmp = fit.paper_comparison()
        print(f"  beside the paper's results (Fig. 10a: 1 - R^2 < {cmp['paper_one_minus_r2_below']:g}, SSR < "
              f"{cmp['paper_ssr_mm2_below']:g} mm^2): 1 - R^2 = {cmp['one_minus_r2']:.3g} "
              f"({'within' if cmp['within_paper_one_minus_r2'] else 'above'}), SSR = {cmp['ssr_mm2']:.3g} mm^2 "
              f"({'within' if cmp['within_paper_ssr'] else 'above'})")
        if plot:
            print(f"plot: {plot}")
        if stored:
            print(f"stored in {stored} (previous fit kept in arm.calibration_history)")
    return 0


def cmd_repeatability(args) -> int:
    """``exoframe calibrate repeatability``: each wearing's length deviation from the first vs a bound; exit code."""
    from exoframe.calibration.plots import plot_repeatability
    from exoframe.calibration.repeatability import load_repeatability_csv, repeatability
    from exoframe.calibration.rheostat import CalibrationError

    try:
        res = repeatability(load_repeatability_csv(args.data), args.bound_mm)
    except CalibrationError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    plot = None
    if not args.no_plot:
        default_png = Path(args.data).with_name(Path(args.data).stem + "_repeatability.png")
        plot = plot_repeatability(res, args.plot or default_png)
    if args.json:
        print(json.dumps(res.as_json()))
    else:
        for s in res.segments:
            flag = f"  FLAGGED wearings {list(s.flagged_wearings)}" if s.flagged_wearings else ""
            print(f"{s.segment:10s} n = {len(s.lengths_mm)}  mean dL {s.mean_mm:+.3f} mm  std {s.std_mm:.3f} mm  "
                  f"max |dL| {s.max_abs_mm:.3f} mm (bound {res.bound_mm:g}){flag}")
        if plot:
            print(f"plot: {plot}")
    return 0 if res.ok else 1
