"""Every subsystem's own benchmark for ``exoframe bench``: the core's, listed here, and the plugins', which
join through the ``exoframe_benchmarks`` hook (:mod:`exoframe.hooks`), so no plugin is named in the core.

Each benchmark is ``(label, run)`` with ``run(n) -> dict`` of statistics (µs). One that fails or cannot be
imported is reported in the output (``{"error": ...}`` / ``{"unavailable": ...}``), never fatal.
"""

from __future__ import annotations

import gc
import importlib
from typing import Callable

#: the core's subsystem benchmarks: (label, module, function); each function takes n and returns a dict.
#: ``bench_mappings`` also takes the profile (its slave arm is the profile's choice).
CORE_BENCHES = (
    ("exo", "exoframe.bench.exo", "bench_exo"),
    ("feedback", "exoframe.bench.feedback", "bench_feedback"),
    ("safety", "exoframe.bench.safety", "bench_safety"),
    ("mappings", "exoframe.bench.mappings", "bench_mappings"),
    ("link", "exoframe.bench.link", "bench_link"),
    ("recording", "exoframe.bench.recording", "bench_recording"),
    ("view", "exoframe.bench.view", "bench_view"),
    ("passivity", "exoframe.bench.passivity", "bench_passivity"),
)
#: core benchmarks that need the operator's profile as a second argument
NEEDS_PROFILE = ("mappings", "recording", "view")


def _failure(err: BaseException) -> dict:
    key = "unavailable" if isinstance(err, ImportError) else "error"
    return {key: f"{type(err).__name__}: {err}"}


def _core(label: str, module: str, func: str, profile) -> Callable[[int], dict]:
    def run(n: int) -> dict:
        fn = getattr(importlib.import_module(module), func)
        return fn(n, profile) if label in NEEDS_PROFILE else fn(n)

    return run


def subsystem_benches(profile=None) -> tuple[list[tuple[str, Callable[[int], dict]]], dict]:
    """(benchmarks as ``(label, run)``, failures by label): the core's, then each plugin's from the hook.

    A hook implementation that raises, or returns something other than ``(label, run)`` pairs, is a failure
    under its plugin's name; a plugin label that repeats one already listed is a failure under that label.
    """
    from exoframe.hooks import hook_load_errors, plugin_manager

    benches = [(label, _core(label, module, func, profile)) for label, module, func in CORE_BENCHES]
    failed: dict = {}
    pm = plugin_manager()
    for name, err in hook_load_errors():
        failed[f"hooks:{name}"] = {"unavailable": err}
    for impl in pm.hook.exoframe_benchmarks.get_hookimpls():
        try:
            kwargs = {"profile": profile} if "profile" in impl.argnames else {}
            entries = list(impl.function(**kwargs) or ())
            for label, run in entries:
                if not callable(run):
                    raise TypeError(f"benchmark {label!r}: run is not callable")
        except Exception as err:  # a broken plugin never takes the others down
            failed[impl.plugin_name] = _failure(err)
            continue
        for label, run in entries:
            if any(label == have for have, _ in benches):
                failed[f"{impl.plugin_name}:{label}"] = {"error": f"label {label!r} is already taken"}
            else:
                benches.append((str(label), run))
    return benches, failed


def run_subsystem_benches(n: int, only: list[str] | None = None, profile=None, progress=None) -> dict:
    """Each subsystem's benchmark with ``n`` iterations: {label: stats}; a failure is reported, not fatal.

    Args:
        n: iterations per benchmark.
        only: labels to run (None: all); a requested label that no benchmark has is reported as unavailable.
        profile: the operator's profile (the mappings benchmark's slave arm is its slave plugin); None: the
            benchmarks that need one are reported as unavailable.
        progress: called with each benchmark's label before it runs (the CLI's progress bar), or None.
    """
    benches, failed = subsystem_benches(profile)
    out = {}
    for label, run in benches:
        if only and label not in only:
            continue
        if progress is not None:
            progress(label)
        gc.collect()
        gc.disable()  # the code's own cost; collector pauses show in the paced loop's numbers
        try:
            out[label] = run(n)
        except Exception as err:
            out[label] = _failure(err)
        finally:
            gc.enable()
    for label, d in failed.items():
        if not only or label in only:
            out[label] = d
    known = {label for label, _ in benches}
    for label in only or ():
        if label not in known and label not in out:
            out[label] = {"unavailable": f"no benchmark {label!r}; installed: {', '.join(sorted(known))}"}
    return out


def selected_labels(only: list[str] | None = None, profile=None) -> list[str]:
    """The labels :func:`run_subsystem_benches` runs for ``only`` (a progress bar's steps)."""
    benches, _ = subsystem_benches(profile)
    return [label for label, _ in benches if not only or label in only]
