"""``exoframe`` entry point: builds the argparse tree from the core commands (``exoframe experiment`` with
the core's and the plugins' experiments, :mod:`exoframe.cli.experiment_cmd`) and the plugins'
``exoframe_add_commands`` hooks. A subsystem or plugin whose commands fail to load is reported, never fatal."""

from __future__ import annotations

import argparse
import importlib
import sys
import traceback

from exoframe import __version__

#: core command modules, each with add_parser(subparsers)
CORE_COMMANDS = (
    "exoframe.cli.run_cmd",
    "exoframe.cli.plugins_cmd",
    "exoframe.cli.profile_cmd",
    "exoframe.cli.bench_cmd",
    "exoframe.cli.exo_cmd",
    "exoframe.cli.calibrate_cmd",
    "exoframe.cli.link_cmd",
    "exoframe.cli.experiment_cmd",
    "exoframe.cli.record_cmd",
    "exoframe.cli.replay_cmd",
    "exoframe.cli.view_cmd",
    "exoframe.cli.doctor_cmd",
)

LOAD_ERRORS: list[tuple[str, str]] = []


def _add_from(module: str, subparsers) -> None:
    try:
        importlib.import_module(module).add_parser(subparsers)
    except ModuleNotFoundError as err:
        if err.name != module:  # a missing dependency inside an existing module is an error worth showing
            LOAD_ERRORS.append((module, f"{type(err).__name__}: {err}"))
    except Exception as err:  # one broken subsystem never takes the CLI down
        LOAD_ERRORS.append((module, f"{type(err).__name__}: {err}"))


def build_parser() -> argparse.ArgumentParser:
    """The ``exoframe`` parser with every command that loads; the others are listed in ``LOAD_ERRORS``."""
    parser = argparse.ArgumentParser(prog="exoframe", description="Exoskeleton teleoperation of robot arms.")
    parser.add_argument("--version", action="version", version=f"exoframe {__version__}")
    parser.add_argument("--debug", action="store_true", help="on an error, show the full traceback")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for mod in CORE_COMMANDS:
        _add_from(mod, sub)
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
    parser = build_parser()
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
