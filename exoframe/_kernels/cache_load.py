"""Loading exoframe's cached compiled passes without numba's full target refresh first.

Why: numba's disk cache calls ``target_context.refresh()`` before its first load. That imports every lowering
registry numba has (``numba.np.arraymath``, whose BLAS check imports ``scipy.linalg``; ``npyimpl``; the typed
containers; ``cffi``'s parser; ...): 0.5-0.8 s of a 4 s ``exoframe run``'s whole process on a loaded 2-core
machine, for a run that compiles nothing. A load needs none of it: the cached object code is linked against the
symbols numba registers when it is imported (its helper library) and when its runtime (NRT) is initialised,
and a pass that needs more (hashing) re-registers it itself on load (numba's ``reload_init``). What the
registries are for is compiling, and numba's compiler refreshes the context itself before every compilation
(``CompilerBase.__init__``), so a cache miss, a plugin's own ``@njit`` or a new signature still get all of them.

So :func:`install` wraps :meth:`numba.core.caching.Cache.load_overload`: for a pass defined in one of
exoframe's own source trees (this package, the bundled plugins: the passes the test suite loads and runs), the
runtime is initialised and the entry loaded directly; any error there, or any other pass, takes numba's own path
(refresh, then load), so the worst case is the time it always took. Set ``EXOFRAME_NUMBA_FULL_REFRESH=1`` to
turn it off.
"""

from __future__ import annotations

import os
from pathlib import Path

#: the environment variable that turns the direct load off (numba's own path for every pass)
OFF_ENV = "EXOFRAME_NUMBA_FULL_REFRESH"


def _own_roots() -> tuple[str, ...]:
    """The source directories whose passes are loaded directly: exoframe's package and the bundled plugins'."""
    pkg = Path(__file__).resolve().parents[1]
    roots = [str(pkg)]
    plugins = pkg.parent / "plugins"
    if plugins.is_dir():
        roots.append(str(plugins))
    return tuple(r.rstrip(os.sep) + os.sep for r in roots)


def install() -> bool:
    """Wrap numba's cache load (once per process); False when it is off or numba lacks what it relies on."""
    if os.environ.get(OFF_ENV):
        return False
    try:
        from numba.core import caching
        from numba.core.runtime import rtsys
    except ImportError:
        return False
    cache_cls = caching.Cache
    original = cache_cls.load_overload
    if getattr(original, "_exoframe_direct", False):
        return True
    if not all(hasattr(cache_cls, a) for a in ("_load_overload", "_guard_against_spurious_io_errors", "__init__")):
        return False
    roots = _own_roots()

    def load_overload(self, sig, target_context):
        code = getattr(getattr(self, "_py_func", None), "__code__", None)
        if code is not None and code.co_filename.startswith(roots):
            try:
                rtsys.initialize(target_context)  # what refresh() does first, and all a load needs of it
                with self._guard_against_spurious_io_errors():
                    res = self._load_overload(sig, target_context)
                if res is not None:
                    return res
            except Exception:  # numba's own path below: refresh, then load (or compile)
                pass
        return original(self, sig, target_context)

    load_overload._exoframe_direct = True  # type: ignore[attr-defined]
    load_overload.__doc__ = original.__doc__
    cache_cls.load_overload = load_overload
    return True
