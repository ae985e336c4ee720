"""Subsystem benchmarks: the core's listed in exoframe.bench.subsystems, the plugins' joined through the
``exoframe_benchmarks`` hook; a failing or unavailable one is reported, never fatal."""

import ast
from pathlib import Path

from exoframe.bench.subsystems import CORE_BENCHES, run_subsystem_benches, subsystem_benches
from exoframe.hooks import hookimpl, plugin_manager

ROOT = Path(__file__).resolve().parents[2]


class LabBenches:
    """A lab's hook plugin: one working benchmark, one that raises, one whose module is missing."""

    @hookimpl
    def exoframe_benchmarks(self, profile):
        def missing(n):
            import exoframe_no_such_plugin  # noqa: F401

        def broken(n):
            raise RuntimeError("the bus is down")

        return [("lab-ok", lambda n: {"p50_us": 1.0, "n": n, "profile": profile}), ("lab-broken", broken),
                ("lab-missing", missing)]


class BadHook:
    @hookimpl
    def exoframe_benchmarks(self):
        raise RuntimeError("no benchmarks today")


def test_core_benches_name_no_plugin():
    labels = [label for label, _, _ in CORE_BENCHES]
    assert labels == ["exo", "feedback", "safety", "mappings", "link", "recording", "view", "passivity"]
    assert all(module.startswith("exoframe.bench.") for _, module, _ in CORE_BENCHES)
    # no bench module imports a plugin distribution or names one as a string
    for path in (ROOT / "exoframe" / "bench").glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            elif isinstance(node, ast.Constant) and isinstance(node.value, str):
                names = [node.value]
            assert not any(n.startswith(("exoframe_", "example_slave")) for n in names), (path.name, names)


def test_aimech_registers_its_benchmark_through_the_hook():
    benches, failed = subsystem_benches()
    labels = [label for label, _ in benches]
    assert labels[:7] == ["exo", "feedback", "safety", "mappings", "link", "recording", "view"]
    assert "aimech" in labels and not failed


def test_plugin_benchmarks_join_and_failures_are_reported():
    pm = plugin_manager()
    lab, bad = LabBenches(), BadHook()
    pm.register(lab, name="lab")
    pm.register(bad, name="bad-lab")
    try:
        out = run_subsystem_benches(7, ["lab-ok", "lab-broken", "lab-missing", "bad-lab", "nope"], profile="P")
    finally:
        pm.unregister(lab)
        pm.unregister(bad)
    assert out["lab-ok"] == {"p50_us": 1.0, "n": 7, "profile": "P"}
    assert out["lab-broken"] == {"error": "RuntimeError: the bus is down"}
    assert "ModuleNotFoundError" in out["lab-missing"]["unavailable"]
    assert out["bad-lab"] == {"error": "RuntimeError: no benchmarks today"}
    assert "no benchmark 'nope'" in out["nope"]["unavailable"]


def test_a_plugin_cannot_take_a_core_label():
    class Clash:
        @hookimpl
        def exoframe_benchmarks(self):
            return [("exo", lambda n: {})]

    pm = plugin_manager()
    clash = Clash()
    pm.register(clash, name="clash")
    try:
        benches, failed = subsystem_benches()
    finally:
        pm.unregister(clash)
    assert [label for label, _ in benches].count("exo") == 1
    assert "already taken" in failed["clash:exo"]["error"]


def test_the_mappings_benchmark_needs_a_profile_for_its_arm():
    out = run_subsystem_benches(10, ["mappings"])
    assert "needs a profile" in out["mappings"]["error"]
