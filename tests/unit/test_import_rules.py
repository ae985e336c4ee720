"""The package's import rules, read from the source by AST (nothing is imported or executed).

Over the package code of ``exoframe/`` and of every ``plugins/*/`` distribution (not their tests, except
for rule c, which also reads ``plugins/*/tests``):

a. no import circle among the modules: module-level and function-level imports both count, and
   ``from P import name`` counts as importing ``P`` (its ``__init__``) and, when it is a module, ``P.name``;
b. exoframe's core never imports a plugin package (a package under ``plugins/``), neither by an import
   statement nor by a string naming it (an ``import_module`` argument, or a string constant that is a
   dotted path into a plugin package, e.g. a table of modules to import later);
c. a plugin imports only exoframe's public surface (:data:`PUBLIC_SURFACE`, documented in
   ``docs/plugins.md``), never a private module or name (one starting with ``_``); a plugin's tests may
   also import :data:`PLUGIN_TEST_EXTRAS`.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: what a plugin may import of exoframe; ``X.*``: the module ``X`` and its public submodules, ``X``: only ``X``
#: (the same list, with what each module is for, is in docs/plugins.md)
PUBLIC_SURFACE = (
    "exoframe.kinds.*",
    "exoframe.kinematics.*",
    "exoframe.exo.*",
    "exoframe.slave_control.*",
    "exoframe.testing.*",
    "exoframe.hooks",
    "exoframe.exceptions",
    "exoframe.messages",
    "exoframe.profile",
    "exoframe.clock",
)

#: what a plugin's own tests (``plugins/*/tests``) may import of exoframe besides :data:`PUBLIC_SURFACE`:
#: the runtime's package-level API (``from exoframe.runtime import build_session``, not its modules), the CLI
#: entry point, the registry and the zero-dependency reference plugins
PLUGIN_TEST_EXTRAS = (
    "exoframe.runtime",
    "exoframe.cli.main",
    "exoframe.registry",
    "exoframe.builtin.*",
)


@dataclass(frozen=True)
class Import:
    """One import in a module: the modules it names (``target`` first), where, and whether in a function."""

    module: str
    target: str
    names: tuple
    lineno: int
    in_function: bool


def module_name(path: Path, base: Path) -> tuple[str, bool]:
    """Dotted module name of ``path`` relative to the directory holding its top package; is it a package."""
    parts = list(path.relative_to(base).with_suffix("").parts)
    is_pkg = parts[-1] == "__init__"
    if is_pkg:
        parts.pop()
    return ".".join(parts), is_pkg


def imports_of(source: str, module: str, is_package: bool = False) -> list[Import]:
    """Every import statement in ``source`` (module ``module``), relative ones resolved."""
    tree = ast.parse(source)
    out = []
    package = module if is_package else module.rpartition(".")[0]

    def visit(node, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inner = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, ast.Import):
                for a in child.names:
                    out.append(Import(module, a.name, (), child.lineno, in_function))
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package.split(".")
                    base = base[:len(base) - (child.level - 1)] if child.level > 1 else base
                    target = ".".join(base + ([child.module] if child.module else []))
                else:
                    target = child.module
                out.append(Import(module, target, tuple(a.name for a in child.names), child.lineno, in_function))
            visit(child, inner)

    visit(tree, False)
    return out


def module_strings(source: str) -> list[tuple[str, int]]:
    """String constants of ``source`` that are not docstrings, with their line numbers."""
    tree = ast.parse(source)
    docs = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                docs.add(id(first.value))
    return [(n.value, n.lineno) for n in ast.walk(tree)
            if isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in docs]


def edges(imports: list[Import], known: set[str]) -> list[tuple[str, str, Import]]:
    """(importer, imported, import) for every import of a module in ``known``."""
    out = []
    for imp in imports:
        for t in [imp.target] + [f"{imp.target}.{n}" if imp.target else n for n in imp.names]:
            if t in known and t != imp.module:
                out.append((imp.module, t, imp))
    return out


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle (``[a, b, ..., a]``) per strongly connected component of ``graph`` that has one (Tarjan)."""
    index, low, on, stack, comps = {}, {}, set(), [], []
    counter = [0]

    def strong(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            comps.append(set(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    cycles = []
    for comp in comps:
        start = min(comp)
        if len(comp) == 1 and start not in graph.get(start, ()):
            continue
        # shortest way back to start inside the component (breadth first)
        prev, frontier, found = {start: None}, [start], None
        while frontier and found is None:
            nxt = []
            for v in frontier:
                for w in sorted(graph.get(v, ())):
                    if w == start:
                        found = v
                        break
                    if w in comp and w not in prev:
                        prev[w] = v
                        nxt.append(w)
                if found is not None:
                    break
            frontier = nxt
        path = [start]
        v = found
        while v is not None and v != start:
            path.append(v)
            v = prev[v]
        cycles.append([start] + path[1:][::-1] + [start])
    return sorted(cycles)


def allowed(module: str, rules: tuple) -> bool:
    """Is ``module`` covered by one of ``rules`` (``X.*``: X and its public submodules; ``X``: only X)?"""
    for rule in rules:
        if rule.endswith(".*"):
            base = rule[:-2]
            if module == base or (module.startswith(base + ".") and
                                  not any(p.startswith("_") for p in module[len(base) + 1:].split("."))):
                return True
        elif module == rule:
            return True
    return False


def surface_violations(imports: list[Import], rules: tuple) -> list[str]:
    """Imports of exoframe beyond ``rules``: a module outside them, or a private name of an allowed one."""
    bad = []
    for imp in imports:
        if imp.target != "exoframe" and not imp.target.startswith("exoframe."):
            continue
        where = f"{imp.module}:{imp.lineno}"
        if allowed(imp.target, rules):
            private = [n for n in imp.names if n.startswith("_")]
            if private:
                bad.append(f"{where} imports private {', '.join(private)} from {imp.target}")
            continue
        if imp.names and imp.target == "exoframe":  # from exoframe import kinds
            for n in imp.names:
                if not allowed(f"exoframe.{n}", rules):
                    bad.append(f"{where} imports exoframe.{n}, outside the public surface")
            continue
        bad.append(f"{where} imports {imp.target}" + (f" ({', '.join(imp.names)})" if imp.names else "")
                   + ", outside the public surface")
    return bad


def plugin_name_violations(imports: list[Import], strings: list[tuple[str, int]], module: str,
                           plugin_packages: set[str]) -> list[str]:
    """Core code naming a plugin package: an import of one, or a string that is a dotted path into one."""
    bad = []
    for imp in imports:
        top = imp.target.split(".")[0]
        if top in plugin_packages:
            bad.append(f"{module}:{imp.lineno} imports the plugin module {imp.target}")
    pat = re.compile(r"^(%s)(\.[A-Za-z_]\w*)*(:[A-Za-z_]\w*)?$" % "|".join(map(re.escape, sorted(plugin_packages))))
    for s, line in strings:
        if pat.match(s):
            bad.append(f"{module}:{line} names the plugin module {s!r} (for import_module)")
    return bad


# -- the package on disk ----------------------------------------------------------------------------------
@dataclass
class Tree:
    """Sources of the core, the plugins' package code and the plugins' tests, by module name."""

    core: dict
    plugins: dict
    plugin_tests: dict
    plugin_packages: set
    packages: set  # module names that are packages


def read_tree(root: Path = ROOT) -> Tree:
    core, plugins, tests, pkgs, packages = {}, {}, {}, set(), set()
    for path in sorted((root / "exoframe").rglob("*.py")):
        name, is_pkg = module_name(path, root)
        core[name] = path.read_text()
        if is_pkg:
            packages.add(name)
    for dist in sorted(p for p in (root / "plugins").iterdir() if p.is_dir()):
        for init in sorted(dist.glob("*/__init__.py")):
            if init.parent.name == "tests":
                continue
            pkgs.add(init.parent.name)
            for path in sorted(init.parent.rglob("*.py")):
                name, is_pkg = module_name(path, dist)
                plugins[name] = path.read_text()
                if is_pkg:
                    packages.add(name)
        for path in sorted((dist / "tests").rglob("*.py")) if (dist / "tests").is_dir() else ():
            tests[f"{dist.name}/tests/{path.relative_to(dist / 'tests')}"] = path.read_text()
    return Tree(core, plugins, tests, pkgs, packages)


def import_graph(sources: dict, packages: set) -> tuple[dict, dict]:
    """Module -> set of imported modules, and (importer, imported) -> the first import making that edge."""
    known = set(sources)
    graph, where = {m: set() for m in sources}, {}
    for m, src in sources.items():
        for a, b, imp in edges(imports_of(src, m, m in packages), known):
            graph[a].add(b)
            where.setdefault((a, b), imp)
    return graph, where


def describe_cycle(cycle: list[str], where: dict) -> str:
    steps = []
    for a, b in zip(cycle, cycle[1:]):
        imp = where[(a, b)]
        steps.append(f"{a}:{imp.lineno}{' (in a function)' if imp.in_function else ''}")
    return " -> ".join(steps) + f" -> {cycle[-1]}"


# -- the rules on the package -----------------------------------------------------------------------------
def test_no_import_circle():
    t = read_tree()
    graph, where = import_graph({**t.core, **t.plugins}, t.packages)
    cycles = [describe_cycle(c, where) for c in find_cycles(graph)]
    assert not cycles, "import circles:\n  " + "\n  ".join(cycles)


def test_core_imports_no_plugin():
    t = read_tree()
    bad = []
    for m, src in t.core.items():
        bad += plugin_name_violations(imports_of(src, m, m in t.packages), module_strings(src), m, t.plugin_packages)
    assert not bad, "exoframe's core names plugin packages:\n  " + "\n  ".join(bad)


def test_plugins_import_only_the_public_surface():
    t = read_tree()
    bad = []
    for m, src in t.plugins.items():
        bad += surface_violations(imports_of(src, m, m in t.packages), PUBLIC_SURFACE)
    for m, src in t.plugin_tests.items():
        bad += surface_violations(imports_of(src, m), PUBLIC_SURFACE + PLUGIN_TEST_EXTRAS)
    assert not bad, "plugins import exoframe beyond its public surface (docs/plugins.md):\n  " + "\n  ".join(bad)


def test_the_public_surface_exists_and_is_documented():
    t = read_tree()
    doc = (ROOT / "docs" / "plugins.md").read_text()
    for rule in PUBLIC_SURFACE + PLUGIN_TEST_EXTRAS:
        mod = rule.removesuffix(".*")
        assert mod in t.core, f"{rule}: no such module in exoframe/"
        assert f"`{mod}`" in doc, f"docs/plugins.md does not name `{mod}`"


# -- the checker itself on small sources ------------------------------------------------------------------
def test_checker_finds_a_cycle_through_a_function_level_import():
    sources = {
        "pkg": "",
        "pkg.a": "from pkg.b import f\n",
        "pkg.b": "def f():\n    from pkg import c\n    return c\n",
        "pkg.c": "import os\nimport pkg.a\n",
        "pkg.d": "from pkg.a import x  # not in the circle\n",
    }
    graph, where = import_graph(sources, {"pkg"})
    cycles = find_cycles(graph)
    assert cycles == [["pkg.a", "pkg.b", "pkg.c", "pkg.a"]]
    assert describe_cycle(cycles[0], where) == "pkg.a:1 -> pkg.b:2 (in a function) -> pkg.c:2 -> pkg.a"


def test_checker_resolves_relative_imports():
    sources = {"pkg": "from . import a\n", "pkg.a": "from .b import y\n", "pkg.b": "x = 1\n", "pkg.sub": "",
               "pkg.sub.m": "from ..a import z\nfrom . import n\n", "pkg.sub.n": "", "pkg.s": "from pkg import s\n"}
    graph, _ = import_graph(sources, {"pkg", "pkg.sub"})
    assert graph["pkg"] == {"pkg.a"} and graph["pkg.a"] == {"pkg.b"} and graph["pkg.s"] == {"pkg"}
    assert graph["pkg.sub.m"] == {"pkg.a", "pkg.sub", "pkg.sub.n"}
    assert find_cycles(graph) == []
    graph["pkg.b"].add("pkg")
    assert find_cycles(graph) == [["pkg", "pkg.a", "pkg.b", "pkg"]]


def test_checker_finds_core_naming_a_plugin():
    src = ('"""Docstrings may name exoframe_demo freely."""\n'
           "import importlib\n"
           "BENCHES = [('demo', 'exoframe_demo.bench', 'run')]\n"
           "def load():\n"
           "    from exoframe_demo.slave import DemoSlave\n"
           "    return importlib.import_module('exoframe_demo')\n"
           "MESSAGE = 'see exoframe_demo for an example'\n")
    bad = plugin_name_violations(imports_of(src, "exoframe.bench.x"), module_strings(src), "exoframe.bench.x",
                                 {"exoframe_demo"})
    assert bad == ["exoframe.bench.x:5 imports the plugin module exoframe_demo.slave",
                   "exoframe.bench.x:3 names the plugin module 'exoframe_demo.bench' (for import_module)",
                   "exoframe.bench.x:6 names the plugin module 'exoframe_demo' (for import_module)"]


def test_checker_finds_a_plugin_importing_beyond_the_surface():
    src = ("from exoframe.kinds.slave import SlaveRobot\n"
           "from exoframe.kinematics.chain import ChainPose, _private_helper\n"
           "from exoframe import kinds, registry\n"
           "import exoframe._kernels.common\n"
           "from exoframe.kinematics._work import buffers\n"
           "def later():\n"
           "    from exoframe.runtime.session import Session\n"
           "from exoframe.runtime import build_session\n")
    bad = surface_violations(imports_of(src, "exoframe_demo.slave"), PUBLIC_SURFACE)
    assert bad == [
        "exoframe_demo.slave:2 imports private _private_helper from exoframe.kinematics.chain",
        "exoframe_demo.slave:3 imports exoframe.registry, outside the public surface",
        "exoframe_demo.slave:4 imports exoframe._kernels.common, outside the public surface",
        "exoframe_demo.slave:5 imports exoframe.kinematics._work (buffers), outside the public surface",
        "exoframe_demo.slave:7 imports exoframe.runtime.session (Session), outside the public surface",
        "exoframe_demo.slave:8 imports exoframe.runtime (build_session), outside the public surface",
    ]
    # a plugin's tests may use the runtime's package API, not its modules
    bad = surface_violations(imports_of(src, "demo/tests/test_x.py"), PUBLIC_SURFACE + PLUGIN_TEST_EXTRAS)
    assert [b.split(" ", 1)[0] for b in bad] == ["demo/tests/test_x.py:2", "demo/tests/test_x.py:4",
                                                 "demo/tests/test_x.py:5", "demo/tests/test_x.py:7"]
