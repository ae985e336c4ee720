"""``exoframe`` entry point: builds the argparse tree from the core commands (``exoframe experiment`` with
the core's and the plugins' experiments, :mod:`exoframe.cli.experiment_cmd`) and the plugins'
``exoframe_add_commands`` hooks. A subsystem or plugin whose commands fail to load is reported, never fatal."""

from __future__ import annotations

import argparse
import importlib
import sys
import traceback

from exoframe import __version__
from exoframe.cli.suggest import SuggestingParser

#: core commands: name -> (module with add_parser(subparsers), its one-line help). Only the module of the
#: command being run is imported; the others are listed by this help alone (``exoframe --help`` loads none;
#: tests/unit/test_cli_lazy.py checks each help against its module's)
CORE_COMMANDS = {
    "run": ("exoframe.cli.run_cmd", "run a teleoperation session; writes summary.json, trace.csv, plots"),
    "plugins": ("exoframe.cli.plugins_cmd", "list installed plugins (masters, slaves, mappings, feedback)"),
    "profile": ("exoframe.cli.profile_cmd", "create, show, list and validate operator profiles"),
    "bench": ("exoframe.cli.bench_cmd", "benchmark the teleop tick (medians and p99), not a test"),
    "exo": ("exoframe.cli.exo_cmd", "the exoskeleton model: export a URDF, forward kinematics, G(q)"),
    "calibrate": ("exoframe.cli.calibrate_cmd", "arm-length sensor calibration and repeatability (Fig. 10); the "
                                                "exoskeleton's gravity and friction (dynamics)"),
    "link": ("exoframe.cli.link_cmd", "networked link: make certificates, check a security file, benchmark"),
    "experiment": ("exoframe.cli.experiment_cmd", "run one of the paper's experiments (full-length by default)"),
    "record": ("exoframe.cli.record_cmd", "inspect and export MCAP recordings (DIR/run.mcap)"),
    "replay": ("exoframe.cli.replay_cmd", "replay a recording's operator (run.mcap) into a slave"),
    "view": ("exoframe.cli.view_cmd", "show a recording (run.mcap) in the browser: 3-D scene, time slider"),
    "doctor": ("exoframe.cli.doctor_cmd", "check this machine for real-time runs: kernel, limits, CAN, a paced "
                                          "loop; each line a verdict with its fix"),
}

LOAD_ERRORS: list[tuple[str, str]] = []


def _add_from(module: str, subparsers) -> None:
    try:
        importlib.import_module(module).add_parser(subparsers)
    except ModuleNotFoundError as err:
        if err.name != module:  # a missing dependency inside an existing module is an error worth showing
            LOAD_ERRORS.append((module, f"{type(err).__name__}: {err}"))
    except Exception as err:  # one broken subsystem never takes the CLI down
        LOAD_ERRORS.append((module, f"{type(err).__name__}: {err}"))


def invoked_command(argv: list[str]) -> str | None:
    """The command word of ``argv`` (the first that is not a top-level option), or None."""
    for word in argv:
        if not word.startswith("-"):
            return word
    return None


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The ``exoframe`` parser: with ``argv``, the full parser of the command it runs and the other core
    commands by name and help only; without, every command's full parser. A command that fails to load is
    listed in ``LOAD_ERRORS``."""
    parser = SuggestingParser(prog="exoframe", description="Exoskeleton teleoperation of robot arms.")
    parser.add_argument("--version", action="version", version=f"exoframe {__version__}")
    parser.add_argument("--debug", action="store_true", help="on an error, show the full traceback")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    chosen = invoked_command(argv) if argv is not None else None
    for name, (mod, help_text) in CORE_COMMANDS.items():
        if argv is None or name == chosen:
            _add_from(mod, sub)
        else:
            sub.add_parser(name, help=help_text)
    experiments = sys.modules.get("exoframe.cli.experiment_cmd")  # loaded above unless it failed to import
    if experiments is not None:
        LOAD_ERRORS.extend(experiments.LOAD_ERRORS)  # an experiment that failed to register, by name
    from exoframe.hooks import hook_load_errors, plugin_manager

    try:
        plugin_manager().hook.exoframe_add_commands(subparsers=sub)
    except Exception as err:
        LOAD_ERRORS.append(("exoframe.hooks", f"{type(err).__name__}: {err}"))
    LOAD_ERRORS.extend(hook_load_errors())
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``exoframe`` with ``argv`` (default: the process's arguments); returns the exit code."""
    from exoframe.cli import quiet

    argv = sys.argv[1:] if argv is None else list(argv)
    quiet.install(quiet.debug_requested(argv))  # no banners, no raw warnings
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    func = getattr(args, "func", None)
    if func is None:
        parser.print_help()
        if LOAD_ERRORS:
            print("\nsome commands could not be loaded:", file=sys.stderr)
            for mod, err in LOAD_ERRORS:
                print(f"  {mod}: {err}", file=sys.stderr)
        return 2
    try:
        return int(func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as err:
        from exoframe.exceptions import ExoframeError, StartupError

        # an error exoframe raised on purpose, a bad value, or the system refusing a file operation anywhere in
        # the CLI: one line (--debug: the traceback first); anything else is a bug and keeps its traceback
        if isinstance(err, (ExoframeError, ValueError, OSError)):
            if getattr(args, "debug", False):
                traceback.print_exc()
            text = str(err) or type(err).__name__
            if isinstance(err, (StartupError, OSError)):  # a plugin's or the system's text: keep it to one line
                text = " ".join(text.split())
            print(f"error: {text}", file=sys.stderr)
            return 2
        raise


if __name__ == "__main__":
    sys.exit(main())
