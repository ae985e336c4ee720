"""``exoframe profile new|show|list|validate``."""

from __future__ import annotations

import sys
from pathlib import Path


def add_parser(subparsers) -> None:
    """Register ``exoframe profile`` and its actions (new, show, list, validate) on ``subparsers``."""
    p = subparsers.add_parser("profile", help="create, show, list and validate operator profiles")
    p.add_argument("--profiles-dir", default=None, help="default: $EXOFRAME_PROFILES_DIR or the user config dir")
    sub = p.add_subparsers(dest="profile_cmd", metavar="ACTION")
    n = sub.add_parser("new", help="create a profile with defaults")
    n.add_argument("name")
    n.add_argument("--upper-arm-mm", type=float, default=330.0)
    n.add_argument("--forearm-mm", type=float, default=255.0)
    n.add_argument("--force", action="store_true", help="overwrite an existing profile")
    n.set_defaults(func=cmd_new)
    s = sub.add_parser("show", help="print a profile (validated) as TOML")
    s.add_argument("name", help="name or path")
    s.set_defaults(func=cmd_show)
    ls = sub.add_parser("list", help="list the profiles in the profiles dir and the shipped examples")
    ls.set_defaults(func=cmd_list)
    v = sub.add_parser("validate", help="validate profile files (non-zero exit on the first bad one)")
    v.add_argument("paths", nargs="+")
    v.set_defaults(func=cmd_validate)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def cmd_new(args) -> int:
    """Create and save a profile with default settings; refuse to overwrite without ``--force``."""
    from exoframe.profile import new_profile, profiles_dir, save_profile

    prof = new_profile(args.name, args.upper_arm_mm, args.forearm_mm)
    path = profiles_dir(args.profiles_dir) / f"{args.name}.toml"
    if path.exists() and not args.force:
        print(f"error: {path} exists; use --force to overwrite", file=sys.stderr)
        return 2
    save_profile(prof, path)
    print(path)
    return 0


def cmd_show(args) -> int:
    """Print a profile as TOML."""
    from exoframe.identification.calfile import CalibrationFileError, active_model
    from exoframe.profile import load_profile, profile_to_toml

    prof = load_profile(args.name, args.profiles_dir)
    print(profile_to_toml(prof), end="")
    try:  # a TOML comment: the output stays a valid profile
        print(f"# dynamics model: {active_model(prof)[0]}")
    except CalibrationFileError as err:
        print(f"# dynamics model: UNUSABLE calibration: {err}")
    return 0


def cmd_list(args) -> int:
    """List the profiles in the profiles directory, then the examples shipped with exoframe (arm lengths,
    plugins), marking the invalid ones; a name found in both resolves to the profiles directory's."""
    from exoframe.profile import SHIPPED_PROFILES_DIR, profiles_dir, shipped_profiles

    d = profiles_dir(args.profiles_dir)
    files = sorted(d.glob("*.toml")) if d.is_dir() else []
    print(f"# {d}")
    for f in files:
        _list_line(f)
    own = {f.stem for f in files}
    print(f"# shipped examples ({SHIPPED_PROFILES_DIR}; by name, e.g. --profile demo)")
    for f in shipped_profiles():
        _list_line(f, " (shadowed by the profiles dir's)" if f.stem in own else "")
    return 0


def _list_line(f: Path, note: str = "") -> None:
    from exoframe.profile import ProfileError, load_profile

    try:
        p = load_profile(f)
        print(f"{f.stem:20s} upper arm {p.arm.upper_arm_mm:g} mm, forearm {p.arm.forearm_mm:g} mm, "
              f"master {p.plugins.master.name}, slave {p.plugins.slave.name}{note}")
    except ProfileError as err:
        print(f"{f.stem:20s} INVALID: {str(err).splitlines()[0]}")


def cmd_validate(args) -> int:
    """Check each profile file and its plugins; exit code 1 when any is invalid."""
    from exoframe.profile import ProfileError, load_profile
    from exoframe.registry import check_profile_plugins

    bad = 0
    for path in args.paths:
        try:
            prof = load_profile(Path(path))
            check_profile_plugins(prof, path)
            print(f"{path}: ok ({prof.name})")
        except ProfileError as err:
            print(str(err), file=sys.stderr)
            bad += 1
    return 1 if bad else 0
