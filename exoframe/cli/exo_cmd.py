"""``exoframe exo urdf|fk|gravity``: bring-up tools for the operator's exoskeleton model."""

from __future__ import annotations

import json
import math
import sys


def _add_lengths(p) -> None:
    p.add_argument("--profile", default=None, help="profile name or .toml path (its arm lengths)")
    p.add_argument("--profiles-dir", default=None)
    p.add_argument("--upper-arm-mm", type=float, default=None)
    p.add_argument("--forearm-mm", type=float, default=None)


def _add_q(p) -> None:
    p.add_argument("--q", required=True, help="seven joint angles Q1,...,Q7 (rad; use --q=-0.1,... for negatives)")
    p.add_argument("--deg", action="store_true", help="--q is in degrees")
    p.add_argument("--passive", default=None, help="six passive scapular values (m, rad), default zero")
    p.add_argument("--json", action="store_true")


def add_parser(subparsers) -> None:
    """Add ``exoframe exo urdf|fk|gravity``."""
    p = subparsers.add_parser("exo", help="the exoskeleton model: export a URDF, forward kinematics, G(q)")
    sub = p.add_subparsers(dest="exo_cmd", metavar="ACTION")
    u = sub.add_parser("urdf", help="write a standalone URDF with the arm lengths baked in as fixed joints")
    _add_lengths(u)
    u.add_argument("-o", "--output", required=True, help="output .urdf file ('-' for stdout)")
    u.add_argument("--fix-passive", action="store_true", help="also bake the passive scapular joints in (at zero)")
    u.set_defaults(func=cmd_urdf)
    f = sub.add_parser("fk", help="handle pose [x, y, z, roll, pitch, yaw] for joint angles")
    _add_lengths(f)
    _add_q(f)
    f.set_defaults(func=cmd_fk)
    g = sub.add_parser("gravity", help="gravity torque G(q) per actuated joint, N m")
    _add_lengths(g)
    _add_q(g)
    g.set_defaults(func=cmd_gravity)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _floats(text: str, n: int, what: str) -> list[float]:
    try:
        vals = [float(x) for x in text.replace(" ", "").split(",") if x != ""]
    except ValueError:
        raise ValueError(f"{what}: {text!r} is not a comma-separated list of numbers") from None
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise ValueError(f"{what}: expected {n} finite comma-separated numbers, got {len(vals)}: {text!r}")
    return vals


def lengths_from_args(args) -> tuple[float, float]:
    """(upper, forearm) mm from --upper-arm-mm/--forearm-mm or the profile (explicit values win)."""
    up, fo = args.upper_arm_mm, args.forearm_mm
    if up is None or fo is None:
        if args.profile is None:
            if up is None and fo is None:
                raise ValueError("give --profile P or both --upper-arm-mm and --forearm-mm")
            raise ValueError("give both --upper-arm-mm and --forearm-mm (or --profile for the missing one)")
        from exoframe.profile import load_profile

        prof = load_profile(args.profile, args.profiles_dir)
        up = prof.arm.upper_arm_mm if up is None else up
        fo = prof.arm.forearm_mm if fo is None else fo
    from exoframe.exo.geometry import check_arm_lengths_mm

    check_arm_lengths_mm(up, fo)
    return up, fo


def _model_and_q(args):
    import numpy as np

    from exoframe.exo.model import ExoModel

    up, fo = lengths_from_args(args)
    q = np.array(_floats(args.q, 7, "--q"))
    if args.deg:
        q = np.radians(q)
    passive = np.zeros(6) if args.passive is None else np.array(_floats(args.passive, 6, "--passive"))
    exo = ExoModel(up, fo)
    lo, hi = exo.q_min_rad, exo.q_max_rad
    outside = [f"{n} {v:.4g} rad (range {a:.4g}..{b:.4g})" for n, v, a, b in zip(exo.joint_names, q, lo, hi)
               if not a <= v <= b]
    if outside:
        print("warning: outside the human range of motion: " + "; ".join(outside), file=sys.stderr)
    exo.update(q, passive)
    return exo, q, up, fo


def _guard(fn):
    def run(args) -> int:
        try:
            return fn(args)
        except ValueError as err:  # includes ProfileError
            print(f"error: {err}", file=sys.stderr)
            return 2
    return run


@_guard
def cmd_urdf(args) -> int:
    """``exoframe exo urdf``: write the exoskeleton's URDF for the given arm lengths; exit code."""
    from exoframe.exo.urdf_builder import build_urdf

    up, fo = lengths_from_args(args)
    text = build_urdf(up, fo, fix_passive=args.fix_passive)
    if args.output == "-":
        sys.stdout.write(text)
    else:
        from exoframe.profile import atomic_write_text

        atomic_write_text(args.output, text)
        print(f"{args.output}: upper arm {up:g} mm, forearm {fo:g} mm")
    return 0


@_guard
def cmd_fk(args) -> int:
    """``exoframe exo fk``: the handle's pose at the given joint angles; exit code."""
    exo, q, up, fo = _model_and_q(args)
    pose = exo.pose6(q)
    rec = {"pose": pose.tolist(), "position_m": pose[:3].tolist(), "rpy_rad": pose[3:].tolist(),
           "quat_xyzw": exo.ee_quat_xyzw.tolist(), "frame": "handle in the exo base frame (x fwd, y left, z up)",
           "upper_arm_mm": up, "forearm_mm": fo, "q_rad": q.tolist()}
    if args.json:
        print(json.dumps(rec))
    else:
        x, y, z, r, p, yw = pose
        print(f"position  x {x:+.6f}  y {y:+.6f}  z {z:+.6f} m")
        print(f"rpy       roll {r:+.6f}  pitch {p:+.6f}  yaw {yw:+.6f} rad")
    return 0


@_guard
def cmd_gravity(args) -> int:
    """``exoframe exo gravity``: the gravity torque G(q) per joint at the given joint angles, N m; exit code."""
    exo, q, up, fo = _model_and_q(args)
    g = {n: float(v) for n, v in zip(exo.joint_names, exo.gravity_nm)}
    if args.json:
        print(json.dumps({"gravity_nm": g, "upper_arm_mm": up, "forearm_mm": fo, "q_rad": q.tolist()}))
    else:
        for n, v in g.items():
            print(f"{n:20s} {v:+9.4f} N m")
    return 0
