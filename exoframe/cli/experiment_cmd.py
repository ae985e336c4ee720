"""``exoframe experiment NAME ...``: the paper's experiments (and any a plugin adds) as commands.

The argument parsing of every experiment lives here; each command validates its flags, loads the profile and
calls the plain functions of its module in :mod:`exoframe.experiments` (typed arguments in, dicts out), then
writes and prints the result. Plugins add experiments through the ``exoframe_experiments`` hook
(:mod:`exoframe.hooks`): ``(name, help, add_arguments)`` entries, registered exactly like the core's. An
experiment whose registration fails is listed in :data:`LOAD_ERRORS`, never fatal.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Callable

from exoframe.cli.common import DEFAULT_PROFILE, add_profile_args


def dumps_json(doc) -> str:
    """``doc`` as the JSON exoframe prints and writes: indented, null for non-finite numbers, final newline."""
    from exoframe.runtime.outputs import dumps_json as dumps

    return dumps(doc)

#: (source, error) for every experiment that could not be registered by the last :func:`add_parser`
LOAD_ERRORS: list[tuple[str, str]] = []


# --- figure8 ----------------------------------------------------------------------------------------------


def _figure8_arguments(p) -> None:
    """``exoframe experiment figure8 [--slave NAME] [--mapping NAME|all] [--out DIR] [--duration S]``."""
    add_profile_args(p)
    p.add_argument("--slave", default=None, help="slave robot plugin (default: the profile's)")
    p.add_argument("--mapping", default=None, help="mapping plugin, or 'all' (default: the profile's)")
    p.add_argument("--out", default="runs/figure8", help="output directory (default runs/figure8)")
    p.add_argument("--duration", type=float, default=10.0, help="simulated time, s (default 10)")
    p.add_argument("--rate", type=float, default=500.0, help="tick rate, Hz (default 500)")
    p.add_argument("--no-pybullet-ik", action="store_true", help="skip the pybullet IK comparison")
    p.add_argument("--link-delay-ticks", type=int, default=0,
                   help="delay the in-process link by this many ticks each way (default 0)")
    p.add_argument("--json", action="store_true", help="print the result document as JSON")
    p.set_defaults(func=_figure8)


def _figure8(args) -> int:
    from exoframe.experiments.figure8 import run_figure8, table
    from exoframe.profile import load_profile

    if not args.duration > 0:
        raise SystemExit(f"--duration must be > 0 s, got {args.duration}")
    if not args.rate > 0:
        raise SystemExit(f"--rate must be > 0 Hz, got {args.rate}")
    profile = load_profile(args.profile, args.profiles_dir)
    from exoframe.cli.run_cmd import check_link_delay_ticks

    check_link_delay_ticks(args.link_delay_ticks)
    doc = run_figure8(profile, args.mapping, args.slave, args.duration, args.rate, args.out,
                      not args.no_pybullet_ik, args.link_delay_ticks)
    if args.json:
        print(dumps_json(doc), end="")
    else:
        print(table(doc))
        print(f"report written to {args.out}")
    return 1 if any("error" in m for m in doc["results"].values()) else 0


# --- gravity ----------------------------------------------------------------------------------------------


def _gravity_arguments(p) -> None:
    """``exoframe experiment gravity [--profile P] [--out DIR] [--duration S] [--json]``."""
    from exoframe.experiments.gravity import GravityParams

    p.add_argument("--profile", default=DEFAULT_PROFILE, help="profile name or .toml path")
    p.add_argument("--profiles-dir", default=None)
    p.add_argument("--out", default="runs/gravity", help="directory for gravity.json and gravity.png")
    p.add_argument("--duration", type=float, default=GravityParams.duration_s, help="s (default 8: two loops)")
    p.add_argument("--rate", type=float, default=GravityParams.rate_hz, help="samples per second")
    p.add_argument("--json", action="store_true", help="print the result JSON")
    p.set_defaults(func=_gravity)


def _gravity(args) -> int:
    from exoframe.experiments.gravity import GravityParams, plot, run_gravity_experiment
    from exoframe.profile import ProfileError, load_profile
    from exoframe.runtime.outputs import write_json_atomic

    try:
        profile = load_profile(args.profile, args.profiles_dir)
        result, series = run_gravity_experiment(profile, GravityParams(duration_s=args.duration, rate_hz=args.rate))
    except (ProfileError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "gravity.json", result)
    png = plot(series, result, out)
    if args.json:
        print(dumps_json(result), end="")
    else:
        print(f"{'joint':20s} {'peak|G| N m':>11s} {'rated N m':>9s} {'80% phys N m':>12s} {'margin N m':>10s}")
        for name, j in result["joints"].items():
            print(f"{name:20s} {j['peak_abs_gravity_nm']:11.3f} {j['motor_rated_nm']:9.1f} "
                  f"{j['physiological_80pct_nm']:12.1f} {j['margin_to_rated_nm']:10.3f}")
        print("columns: peak|G|: the largest gravity-compensation torque along the figure-eight; rated: the "
              "joint motor's rated torque; 80% phys: 80 % of the profile's physiological maximum (the paper's "
              "torque-safety rule); margin: rated - peak|G|")
        print(f"IK converged on {100 * result['ik_converged_fraction']:.1f} % of samples; "
              f"max hand error {result['max_tracking_error_m'] * 1000:.3f} mm")
        print(f"wrote {out / 'gravity.json'} and {png}")
    return 0


# --- ablation ---------------------------------------------------------------------------------------------


def _ablation_arguments(p) -> None:
    """``exoframe experiment ablation [--json] [--out DIR] [--duration S]``."""
    p.add_argument("--json", action="store_true", help="print the result as JSON (no table)")
    p.add_argument("--out", default=None, help="directory for ablation.json and ablation.png "
                                               "(default runs/ablation without --json; none with --json)")
    p.add_argument("--duration", type=float, default=None, help="simulated time, s (default 4)")
    p.add_argument("--operator-stiffness", type=float, default=None,
                   help="operator hand stiffness K_op, N/m (default 400; damping scales with sqrt(K_op))")
    p.set_defaults(func=_ablation)


def _ablation(args) -> int:
    from exoframe.experiments.ablation import ablation_params, format_table, plot, run_ablation
    from exoframe.runtime.outputs import write_json_atomic

    if args.duration is not None and not args.duration > 0:
        raise SystemExit(f"--duration must be > 0 s, got {args.duration}")
    if args.operator_stiffness is not None and not args.operator_stiffness > 0:
        raise SystemExit(f"--operator-stiffness must be > 0 N/m, got {args.operator_stiffness}")
    params = ablation_params(args.duration, args.operator_stiffness)
    result, series = run_ablation(params)
    out = Path(args.out) if args.out else (None if args.json else Path("runs/ablation"))
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(out / "ablation.json", result)
        plot(series, params, out)
    if args.json:
        print(dumps_json(result), end="")
    else:
        print(format_table(result, series))
        print(f"\nparameters: {json.dumps({k: v for k, v in result['params'].items() if k != 'control'})}")
        print(f"control: {json.dumps(result['params']['control'])}")
        print(f"wrote {out / 'ablation.json'} and {out / 'ablation.png'}")
    return 0


# --- contact ----------------------------------------------------------------------------------------------


def _contact_arguments(p) -> None:
    """``exoframe experiment contact [--profile P] [--duration S] [--slave NAME] [--json] [--out DIR]``."""
    from exoframe.experiments.contact import DEFAULT_SLAVE

    p.add_argument("--profile", default=DEFAULT_PROFILE, help="profile name or path (default the demo's)")
    p.add_argument("--profiles-dir", default=None, help="directory of named profiles")
    p.add_argument("--duration", type=float, default=6.0, help="session length per configuration, s")
    p.add_argument("--rate", type=float, default=500.0, help="tick rate, Hz")
    p.add_argument("--wall-x", type=float, default=None, help="a wall facing the robot at this x, m along the "
                                                              "Panda base x, instead of the default table")
    p.add_argument("--slave", default=DEFAULT_SLAVE,
                   help=f"slave plugin (any registered slave plugin name; default {DEFAULT_SLAVE})")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--out", default=None, help="directory for contact.json and each session's files "
                                               "(default runs/contact)")
    p.add_argument("--feedback", action="append", default=[], metavar="NAME",
                   help="also run this installed feedback strategy (a plugin's) beside C0-C3, labelled by its "
                        "name; repeatable")
    from exoframe.cli.stability_cmd import add_contact_law_arguments

    add_contact_law_arguments(p)
    p.set_defaults(func=_contact)


def _contact(args) -> int:
    from exoframe.experiments.contact import format_table, plot, run_contact
    from exoframe.profile import load_profile
    from exoframe.runtime.outputs import write_json_atomic

    profile = load_profile(args.profile, args.profiles_dir)
    if not args.duration > 0:
        raise SystemExit(f"--duration must be > 0 s, got {args.duration}")
    out = Path(args.out or "runs/contact")
    from exoframe.exceptions import PluginError
    from exoframe.registry import list_plugins

    names = sorted(info.name for info in list_plugins("slaves"))
    if args.slave not in names:
        raise SystemExit(f"--slave {args.slave!r} is not a registered slave plugin; installed: {', '.join(names)}")
    from exoframe.experiments.contact import CONFIGS

    configs = dict(CONFIGS)
    fb_names = sorted(info.name for info in list_plugins("feedback"))
    for name in args.feedback:  # an outside strategy joins the comparison, labelled by its own name
        if name not in fb_names:
            raise SystemExit(f"--feedback {name!r} is not an installed feedback strategy; installed: "
                             f"{', '.join(fb_names)}")
        configs.setdefault(name, name)
    from exoframe.cli.stability_cmd import contact_law_kwargs

    law = contact_law_kwargs(args)
    series: dict = {}
    try:
        result = run_contact(profile, args.duration, args.rate, out, wall_x_m=args.wall_x, slave=args.slave,
                             series=series, configs=configs, **law)
    except PluginError as err:
        raise SystemExit(f"--slave {args.slave!r}: {err}") from None
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "contact.json", result)
    plot(series, out, args.wall_x, configs)
    if args.json:
        print(dumps_json(result), end="")
    else:
        print(format_table(result))
        print(f"wrote {out / 'contact.json'}, {out / 'contact.png'} and one session directory per configuration")
    return 0


def _stability_arguments(p) -> None:
    """``exoframe experiment stability ...`` (:mod:`exoframe.cli.stability_cmd`)."""
    from exoframe.cli.stability_cmd import stability_arguments

    stability_arguments(p)


# --- faults -----------------------------------------------------------------------------------------------


def _faults_arguments(p) -> None:
    """``exoframe experiment faults [--profile P] [--rate HZ] [--only NAME ...] [--json]``."""
    p.add_argument("--profile", default=DEFAULT_PROFILE, help="profile name or .toml path")
    p.add_argument("--profiles-dir", default=None)
    p.add_argument("--rate", type=float, default=500.0, help="tick rate, Hz")
    p.add_argument("--only", nargs="*", default=None, help="run only faults whose name contains one of these")
    p.add_argument("--json", action="store_true",
                   help='print [{"fault", "detected_after_ms", "safe_after_ms", "outcome"}, ...]')
    p.set_defaults(func=_faults)


def _faults(args) -> int:
    from exoframe.experiments.faults import format_table, run_faults_experiment
    from exoframe.profile import ProfileError, load_profile

    try:
        profile = load_profile(args.profile, args.profiles_dir)
    except ProfileError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if not (args.rate > 0 and math.isfinite(args.rate)):
        print(f"error: --rate {args.rate}: must be a finite number of Hz > 0", file=sys.stderr)
        return 2
    rows = run_faults_experiment(profile, args.rate, args.only)
    if args.json:
        print(dumps_json(rows), end="")
    else:
        print(format_table(rows))
    return 0 if all(r["outcome"] == "ok" for r in rows) else 1


#: the core's experiments: (name, help, add_arguments), in the order ``exoframe experiment --help`` lists them
CORE_EXPERIMENTS: tuple[tuple[str, str, Callable], ...] = (
    ("figure8", "Fig. 8: the slave reproduces the exoskeleton's figure-eight; compare mappings and pybullet's IK",
     _figure8_arguments),
    ("gravity", "Fig. 9: gravity-compensation torque along the figure-eight", _gravity_arguments),
    ("ablation", "Table 3: 1-DoF rigid-wall ablation of C0-C3", _ablation_arguments),
    ("contact", "C0-C3 in closed loop: 7-DOF exo + pybullet Panda at a wall", _contact_arguments),
    ("stability", "C0-C3 x contact law x stiffness x link delay, passivity layer off/on: bounces and port energy",
     _stability_arguments),
    ("faults", "inject every fault into the simulated session; detection and safe-state times", _faults_arguments),
)


def plugin_experiments() -> tuple[list[tuple[str, str, Callable]], list[tuple[str, str]]]:
    """(experiments from the ``exoframe_experiments`` hook, (plugin, error) for each implementation that failed).

    Each hook implementation is called on its own, so one that raises or returns malformed entries is
    reported and the others are still listed.
    """
    from exoframe.hooks import plugin_manager

    found, errors = [], []
    for impl in plugin_manager().hook.exoframe_experiments.get_hookimpls():
        try:
            entries = [(str(name), str(help_text), add) for name, help_text, add in impl.function() or ()]
            for name, _, add in entries:
                if not callable(add):
                    raise TypeError(f"experiment {name!r}: add_arguments is not callable")
        except Exception as err:  # a broken plugin never takes the CLI down
            errors.append((impl.plugin_name, f"{type(err).__name__}: {err}"))
            continue
        found.extend(entries)
    return found, errors


def add_experiments(experiment_subparsers, names: list[str] | None = None) -> list[tuple[str, str]]:
    """Add each experiment (the core's, then the plugins') to ``experiment_subparsers``; (source, error) list.

    Args:
        experiment_subparsers: the subparsers action of ``exoframe experiment``.
        names: only these experiments (None: all).
    """
    plugins, errors = plugin_experiments()
    taken: set[str] = set()
    for name, help_text, add_arguments in (*CORE_EXPERIMENTS, *plugins):
        if names is not None and name not in names:
            continue
        if name in taken:
            errors.append((f"experiment {name}", "the name is already taken by another experiment"))
            continue
        try:
            sub = experiment_subparsers.add_parser(name, help=help_text)
            add_arguments(sub)
            _with_progress(sub)
        except Exception as err:  # one broken experiment never takes the others down
            errors.append((f"experiment {name}", f"{type(err).__name__}: {err}"))
            continue
        taken.add(name)
    return errors


def _with_progress(parser) -> None:
    """Run the experiment's ``func`` with a progress bar over its steps on a terminal, none with ``--json``
    (:mod:`exoframe.progress`)."""
    func = parser.get_default("func")
    if func is None:
        return

    import functools

    @functools.wraps(func)
    def run(args, _func=func):
        from exoframe import progress

        with progress.shown(progress.wanted(bool(getattr(args, "json", False)))):
            return _func(args)

    parser.set_defaults(func=run)  # run.__wrapped__ is the experiment's own function


def add_parser(subparsers) -> None:
    """Add ``exoframe experiment`` with every experiment; failures go to :data:`LOAD_ERRORS`."""
    exp = subparsers.add_parser("experiment", help="run one of the paper's experiments (full-length by default)")
    exp_sub = exp.add_subparsers(dest="experiment", metavar="EXPERIMENT")
    exp.set_defaults(func=lambda args: (exp.print_help(), 2)[1])
    LOAD_ERRORS[:] = add_experiments(exp_sub)
