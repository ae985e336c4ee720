"""Quiet output for the CLI: no library banners and no raw warnings unless ``exoframe --debug``.

* **Banners.** pybullet's C extension prints ``pybullet build time: ...`` to the process's standard error
  when it is imported. :func:`install` puts an import hook before the other finders that runs that one import
  with file descriptors 1 and 2 pointed at ``/dev/null`` (C's buffers flushed on both sides, so nothing leaks
  later); every other module imports as usual.
* **Warnings.** A warning exoframe or one of its plugins raises on purpose (e.g. a scene parameter an engine
  cannot realise) is shown once, as one ``warning: <message>`` line on stderr, not as Python's
  ``file:line: UserWarning ... return fn(*args)`` pair repeated per session; a library's deprecation and
  runtime warnings (hppfcl's rename, numpy's) are a developer's business and are not shown.

``--debug`` keeps every library print and Python's own warning display.
"""

from __future__ import annotations

import contextlib
import importlib.abc
import os
import sys
import warnings

#: modules whose import prints a banner on standard output
BANNER_MODULES = ("pybullet",)
#: warnings from modules under these packages are the project's own (shown as one line, once)
OWN_PACKAGES = ("exoframe",)

_installed = False
_shown: set[str] = set()


@contextlib.contextmanager
def c_output_silenced(fds: tuple = (1, 2)):
    """Point file descriptors ``fds`` (standard output and error) at ``/dev/null`` for the block: what C code
    prints there (pybullet's banner goes to stderr) is dropped; Python's and C's buffers are flushed first and
    after, so nothing printed before or after is lost or leaks in."""
    import ctypes

    try:
        libc_fflush = ctypes.CDLL(None).fflush
    except (OSError, AttributeError):  # pragma: no cover - no C library to flush
        libc_fflush = None
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    if libc_fflush is not None:
        libc_fflush(None)
    saved = []
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in fds:
            try:
                saved.append((fd, os.dup(fd)))
            except OSError:  # not open: nothing to protect
                continue
            os.dup2(devnull, fd)
        yield
    finally:
        if libc_fflush is not None:
            libc_fflush(None)
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


class _SilentLoader(importlib.abc.Loader):
    """Wraps a module's loader: its creation and execution run with C's standard output and error silenced."""

    def __init__(self, inner) -> None:
        self.inner = inner

    def create_module(self, spec):
        with c_output_silenced():
            return self.inner.create_module(spec)

    def exec_module(self, module) -> None:
        with c_output_silenced():
            self.inner.exec_module(module)


class _BannerFinder(importlib.abc.MetaPathFinder):
    """Finds :data:`BANNER_MODULES` with the other finders and gives them a :class:`_SilentLoader`."""

    def find_spec(self, name, path=None, target=None):
        if name not in BANNER_MODULES:
            return None
        for finder in sys.meta_path:
            if finder is self or not hasattr(finder, "find_spec"):
                continue
            spec = finder.find_spec(name, path, target)
            if spec is not None:
                if spec.loader is not None:
                    spec.loader = _SilentLoader(spec.loader)
                return spec
        return None


def _is_own(filename: str) -> bool:
    parts = filename.replace("\\", "/").split("/")
    return any(p in OWN_PACKAGES or p.startswith(tuple(f"{o}_" for o in OWN_PACKAGES)) for p in parts[-4:])


def _show_once(message, category, filename, lineno, file=None, line=None) -> None:
    """A project's warning as one ``warning:`` line on stderr, once per text; a library's is not shown."""
    if not _is_own(str(filename)):
        return
    text = " ".join(str(message).split())
    if text in _shown:
        return
    _shown.add(text)
    print(f"warning: {text}", file=file or sys.stderr, flush=True)


def install(debug: bool = False) -> None:
    """Silence the banners and reshape the warnings (see the module); ``debug`` leaves everything as is."""
    global _installed
    if debug:
        os.environ[DEBUG_ENV] = "1"
        return
    if _installed:
        return
    _installed = True
    if not any(isinstance(f, _BannerFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, _BannerFinder())
    warnings.showwarning = _show_once
    # a warning raised once per session (one per configuration of an experiment) still reaches _show_once,
    # which prints each text once
    warnings.simplefilter("always", UserWarning)


#: set (to "1") by ``exoframe --debug``; the run's side processes inherit it
DEBUG_ENV = "EXOFRAME_DEBUG"


def library_banners_off() -> None:
    """Silence viser's start and stop banners (``rich.print`` of a URL panel and "(viser) Server stopped" on
    standard output, printed even with ``verbose=False``) in this process: rich's global console is made quiet
    unless ``--debug`` (:data:`DEBUG_ENV`). exoframe prints the view's address itself; its own progress bars
    use their own console."""
    if os.environ.get(DEBUG_ENV) == "1":
        return
    try:
        import rich
    except ImportError:  # pragma: no cover - viser depends on rich
        return
    rich.reconfigure(quiet=True)


def debug_requested(argv) -> bool:
    """True when ``--debug`` is among the top-level arguments (before the parser is built)."""
    return "--debug" in list(argv or ())
