"""pluggy hook specifications: observers of a session, CLI extensions, plugin benchmarks and experiments.

Observers (recorders, dashboards, lab loggers) and plugins that add CLI subcommands, benchmarks or
experiments register under the ``exoframe.hooks`` entry-point group. Hooks are never on the per-tick control
path: telemetry is decimated by the session before it reaches them. Plugin benchmarks and experiments join
``exoframe bench`` and ``exoframe experiment`` through these hooks, so the core names no plugin.
"""

from __future__ import annotations

import sys

import pluggy

PROJECT = "exoframe"
HOOK_GROUP = "exoframe.hooks"

hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


class ExoframeSpec:
    """The hooks exoframe calls."""

    @hookspec
    def exoframe_session_start(self, info: dict) -> None:
        """A session started. ``info``: profile name, plugin names, rate (Hz), clock kind, output dir."""

    @hookspec
    def exoframe_session_stop(self, summary: dict) -> None:
        """A session stopped; ``summary`` is what ``summary.json`` holds."""

    @hookspec
    def exoframe_fault(self, fault) -> None:
        """A fault was raised (an :class:`exoframe.safety.faults.Fault` record). Called once per fault."""

    @hookspec
    def exoframe_telemetry(self, t_s: float, tick: int, values: dict) -> None:
        """Decimated telemetry (a few Hz): a snapshot of the session's main signals."""

    @hookspec
    def exoframe_add_commands(self, subparsers) -> None:
        """Add CLI subcommands: ``p = subparsers.add_parser(...)``; ``p.set_defaults(func=callable)``.

        ``func(args) -> int`` is called with the parsed ``argparse.Namespace`` and returns the exit code.
        """

    @hookspec
    def exoframe_benchmarks(self, profile) -> list:
        """Benchmarks this plugin adds to ``exoframe bench``: a list of ``(label, run)`` pairs.

        ``run(n) -> dict`` times ``n`` iterations of the plugin's own per-tick work and returns its statistics
        (by convention ``p50_us``/``p99_us``/``max_us`` entries, possibly nested); the result is printed and
        put under ``subsystems[label]`` of ``exoframe bench --json``. ``profile`` is the operator's profile the
        bench runs with (None when there is none), for a benchmark that sizes itself to it; an implementation
        may leave the argument out. Keep the hook itself cheap (import heavy modules inside ``run``): an
        ``ImportError`` raised by ``run`` is reported as ``unavailable``, any other exception as ``error``,
        and neither stops the other benchmarks.
        """

    @hookspec
    def exoframe_experiments(self) -> list:
        """Experiments this plugin adds to ``exoframe experiment``: a list of ``(name, help, add_arguments)``.

        For each, ``exoframe experiment <name>`` gets a subparser with ``help``, and ``add_arguments(parser)``
        adds its flags and calls ``parser.set_defaults(func=callable)``; ``func(args) -> int`` is called with
        the parsed ``argparse.Namespace`` and returns the exit code. A name that a core experiment already
        uses is reported, not added.
        """


_manager: pluggy.PluginManager | None = None
#: (sys.path when read, every installed entry point) of :func:`group_entry_points`
_entry_points: tuple | None = None


def group_entry_points(group: str) -> tuple:
    """The installed entry points of ``group`` (``importlib.metadata.entry_points(group=group)``), in the order it
    gives them.

    Every installed distribution's entry points are read once per process, and again whenever ``sys.path``
    has changed: one read takes ~8 ms here, and a run asked for six groups ten times (the plugin kinds, the
    recording's plugin versions, the hooks), each call reading every distribution again (0.12 s of a 4 s
    run's set-up). A distribution installed into a directory already on ``sys.path`` while the process runs is
    seen by the next process."""
    global _entry_points
    from importlib.metadata import entry_points

    key = tuple(sys.path)
    if _entry_points is None or _entry_points[0] != key:
        _entry_points = (key, entry_points())
    return tuple(_entry_points[1].select(group=group))


def plugin_manager() -> pluggy.PluginManager:
    """The process-wide plugin manager, with every ``exoframe.hooks`` entry point loaded.

    A hook plugin that fails to import is skipped and listed in :func:`hook_load_errors`.
    """
    global _manager
    if _manager is None:
        pm = pluggy.PluginManager(PROJECT)
        pm.add_hookspecs(ExoframeSpec)
        pm.load_errors = []  # type: ignore[attr-defined]
        for ep in group_entry_points(HOOK_GROUP):
            try:
                pm.register(ep.load(), name=ep.name)
            except Exception as err:  # a broken observer never takes the framework down
                pm.load_errors.append((ep.name, f"{type(err).__name__}: {err}"))  # type: ignore[attr-defined]
        _manager = pm
    return _manager


def hook_load_errors() -> list[tuple[str, str]]:
    """(name, error) for every hook plugin that failed to load."""
    return list(getattr(plugin_manager(), "load_errors", []))
