"""Commands that answer at once: `exoframe --help` and a light command load no subcommand's heavy modules, and
the help listed for a command not loaded is the command's own."""

from __future__ import annotations

import argparse
import importlib
import json
import subprocess
import sys

import pytest

from exoframe.cli.main import CORE_COMMANDS

HEAVY = ("numpy", "numba", "pinocchio", "pybullet", "matplotlib", "exoframe.runtime.build", "can", "zenoh",
         "exoframe.experiments.contact", "exoframe_aimech.driver")


def _loaded_after(argv: list[str]) -> set[str]:
    code = ("import sys, json\nfrom exoframe.cli.main import main\ntry:\n    main(%r)\nexcept SystemExit:\n    pass\n"
            "print('\\nMODULES' + json.dumps(sorted(sys.modules)))" % (argv,))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120).stdout
    return set(json.loads(out.rsplit("MODULES", 1)[1]))


@pytest.mark.parametrize("argv", [["--help"], ["profile", "--help"]])
def test_help_loads_no_heavy_module(argv):
    loaded = _loaded_after(argv)
    assert not [m for m in HEAVY if m in loaded], sorted(m for m in HEAVY if m in loaded)
    if argv == ["profile", "--help"]:
        assert "exoframe.cli.profile_cmd" in loaded and "exoframe.cli.run_cmd" not in loaded


def test_a_heavy_command_still_loads_what_it_needs():
    assert "exoframe.cli.run_cmd" in _loaded_after(["run", "--help"])


@pytest.mark.parametrize("name", sorted(CORE_COMMANDS))
def test_the_listed_help_is_the_commands_own(name):
    module, listed = CORE_COMMANDS[name]
    sub = argparse.ArgumentParser().add_subparsers()
    importlib.import_module(module).add_parser(sub)
    helps = {a.dest: a.help for a in sub._choices_actions}
    assert helps[name] == listed
