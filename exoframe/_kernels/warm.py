"""Compile every cached numba pass once, at set-up: ``python -m exoframe._kernels.warm`` (``make setup`` runs it).

Why: the passes are compiled on first import and cached beside their sources (``cache=True``). On a fresh clone
nothing is cached yet, so the first processes to import exoframe (pytest-xdist's workers collecting the tests,
and every command those tests start before a cache entry exists) each compile the same passes in parallel:
one ``exoframe run`` takes ~27 s of CPU with a cold cache and ~3 s with a warm one on this 2-core host. Compiling
them here, once, before anything runs in parallel, means every later process loads them.

What it imports: each module of exoframe and of the packages behind its plugin entry points whose source
uses numba (their signatures compile at import); a lazily typed pass compiles on its first call, as before.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import time
from pathlib import Path


def numba_modules(package: str) -> list[str]:
    """Dotted names of ``package``'s modules whose source mentions numba (tests excluded), sorted."""
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        return []
    root = Path(next(iter(spec.submodule_search_locations)))
    names = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root)
        if "tests" in rel.parts or path.name == "warm.py":
            continue
        if "numba" not in path.read_text(encoding="utf-8", errors="replace"):
            continue
        parts = [package, *rel.with_suffix("").parts]
        if parts[-1] == "__init__":
            parts.pop()
        names.append(".".join(parts))
    return names


def plugin_packages() -> list[str]:
    """The top-level packages behind exoframe's plugin entry points (the bundled plugins and any other a lab
    installed), exoframe itself left out, sorted."""
    from importlib.metadata import entry_points

    eps = entry_points()
    tops = {e.value.split(":")[0].split(".")[0] for g in eps.groups if g.startswith("exoframe.")
            for e in eps.select(group=g)}
    return sorted(tops - {"exoframe"})


def main() -> int:
    """Import every numba module; print what was compiled in how long. A module that fails to import (a
    plugin's missing optional dependency) is named in a warning and skipped: it compiles when it is first used,
    as without this step, so set-up never fails here."""
    t0 = time.perf_counter()
    failed = []
    names = [n for pkg in ["exoframe", *plugin_packages()] for n in numba_modules(pkg)]
    for name in names:
        try:
            importlib.import_module(name)
        except Exception as err:  # noqa: BLE001 -- named in a warning below
            failed.append(f"{name}: {type(err).__name__}: {err}")
    print(f"exoframe: compiled or loaded the numba passes of {len(names) - len(failed)} modules in "
          f"{time.perf_counter() - t0:.1f} s")
    for f in failed:
        print(f"warning: not compiled ahead: {f}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
