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


def exit_without_teardown(code: int) -> None:
    """End the process with ``code`` now, as its normal exit would but without tearing the interpreter down.

    Why: after ``exoframe run`` has written its files and reaped its side processes, the interpreter's own
    teardown (freeing numba's, pinocchio's, pybullet's and matplotlib's modules and objects) took 0.3-0.8 s of a
    4 s run's whole process on a loaded machine, and nothing depends on it. What a normal exit does that matters
    is done first: the ``atexit`` handlers (a plugin's, e.g. a driver disabling its motors; logging's flush) and
    the flush of standard output and error. Returns without exiting (the caller exits normally) while a
    non-daemon thread still runs (a normal exit would wait for it) or when a standard stream cannot be flushed
    (a normal exit reports that)."""
    import atexit
    import os
    import threading

    main_thread = threading.main_thread()
    if any(t.is_alive() and not t.daemon for t in threading.enumerate() if t is not main_thread):
        return
    atexit._run_exitfuncs()
    try:
        for stream in (sys.stdout, sys.stderr):
            if stream is not None:
                stream.flush()
    except (OSError, ValueError):
        return
    os._exit(code)


def main(argv: list[str] | None = None) -> int:
    """Run ``exoframe`` with ``argv`` (default: the process's arguments); returns the exit code.

    As the process's entry (``argv`` None: the console script, ``python -m exoframe.cli.main``), a command that
    asks for it (``exit_fast`` in its parser's defaults: ``exoframe run``) ends the process on success without
    the interpreter's teardown (:func:`exit_without_teardown`)."""
    from exoframe.cli import quiet

    entry = argv is None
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
        code = int(func(args) or 0)
        if entry and getattr(args, "exit_fast", False):
            exit_without_teardown(code)
        return code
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
