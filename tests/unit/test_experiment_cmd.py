"""``exoframe experiment``: the core's experiments and the plugins' (``exoframe_experiments`` hook) parsed in
exoframe.cli.experiment_cmd; the experiment modules themselves import nothing from the CLI."""

import ast
from pathlib import Path

import pytest

from exoframe.cli import experiment_cmd
from exoframe.cli.main import build_parser, main
from exoframe.hooks import hookimpl, plugin_manager

ROOT = Path(__file__).resolve().parents[2]
CORE = ["figure8", "gravity", "ablation", "contact", "faults"]


class LabExperiment:
    @hookimpl
    def exoframe_experiments(self):
        def add_arguments(p):
            p.add_argument("--trials", type=int, default=3)
            p.set_defaults(func=lambda args: 40 + args.trials)

        return [("lab-trials", "a lab's own experiment", add_arguments)]


class BrokenExperiments:
    @hookimpl
    def exoframe_experiments(self):
        return [("half-an-entry",)]


def test_experiment_modules_import_nothing_from_cli():
    for path in (ROOT / "exoframe" / "experiments").glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                assert not (node.module or "").startswith("exoframe.cli"), path.name
            elif isinstance(node, ast.Import):
                assert not any(a.name.startswith("exoframe.cli") for a in node.names), path.name
            elif isinstance(node, ast.FunctionDef):
                assert node.name not in ("add_parser", "_cli"), (path.name, node.name)


@pytest.mark.parametrize("name", CORE)
def test_every_core_experiment_has_its_help(name, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["experiment", name, "--help"])
    assert exc.value.code == 0
    assert f"usage: exoframe experiment {name}" in capsys.readouterr().out


def test_core_flags_parse_as_before():
    p = build_parser()
    a = p.parse_args(["experiment", "figure8", "--mapping", "all", "--no-pybullet-ik", "--duration", "2"])
    assert (a.mapping, a.no_pybullet_ik, a.duration, a.rate, a.out) == ("all", True, 2.0, 500.0, "runs/figure8")
    a = p.parse_args(["experiment", "contact", "--wall-x", "0.4"])
    assert a.wall_x == 0.4 and a.duration == 6.0 and a.out is None
    a = p.parse_args(["experiment", "gravity"])
    assert (a.duration, a.rate, a.out) == (8.0, 200.0, "runs/gravity")
    a = p.parse_args(["experiment", "ablation", "--operator-stiffness", "800"])
    assert a.operator_stiffness == 800.0 and a.duration is None
    a = p.parse_args(["experiment", "faults", "--only", "jam", "hardware"])
    assert a.only == ["jam", "hardware"] and a.rate == 500.0


def test_bad_flags_stop_before_running():
    with pytest.raises(SystemExit, match="--duration must be > 0 s"):
        main(["experiment", "ablation", "--duration", "0"])
    with pytest.raises(SystemExit, match="--operator-stiffness must be > 0 N/m"):
        main(["experiment", "ablation", "--operator-stiffness", "-1"])


def test_plugin_experiments_join_and_a_broken_one_is_reported(capsys):
    pm = plugin_manager()
    lab, broken = LabExperiment(), BrokenExperiments()
    pm.register(lab, name="lab")
    pm.register(broken, name="broken-lab")
    try:
        assert main(["experiment", "lab-trials", "--trials", "2"]) == 42
        assert ("broken-lab", "ValueError: not enough values to unpack (expected 3, got 1)") in \
            experiment_cmd.LOAD_ERRORS
        assert main(["experiment"]) == 2
        assert "lab-trials" in capsys.readouterr().out
    finally:
        pm.unregister(lab)
        pm.unregister(broken)


def test_a_plugin_cannot_replace_a_core_experiment():
    class Clash:
        @hookimpl
        def exoframe_experiments(self):
            return [("faults", "not the real one", lambda p: p.set_defaults(func=lambda args: 99))]

    pm = plugin_manager()
    clash = Clash()
    pm.register(clash, name="clash")
    try:
        args = build_parser().parse_args(["experiment", "faults", "--json"])
        assert args.func.__wrapped__ is experiment_cmd._faults  # (inside its progress-bar wrapper)
        assert any("faults" in src and "already taken" in err for src, err in experiment_cmd.LOAD_ERRORS)
    finally:
        pm.unregister(clash)
