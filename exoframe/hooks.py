"""pluggy hook specifications: observers of a session and CLI extensions.

Observers (recorders, dashboards, lab loggers) and plugins that add CLI subcommands register under the
``exoframe.hooks`` entry-point group. Hooks are never on the per-tick control path: telemetry is decimated
by the session before it reaches them.
"""

from __future__ import annotations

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


_manager: pluggy.PluginManager | None = None


def plugin_manager() -> pluggy.PluginManager:
    """The process-wide plugin manager, with every ``exoframe.hooks`` entry point loaded.

    A hook plugin that fails to import is skipped and listed in :func:`hook_load_errors`.
    """
    global _manager
    if _manager is None:
        pm = pluggy.PluginManager(PROJECT)
        pm.add_hookspecs(ExoframeSpec)
        from importlib.metadata import entry_points

        pm.load_errors = []  # type: ignore[attr-defined]
        for ep in entry_points(group=HOOK_GROUP):
            try:
                pm.register(ep.load(), name=ep.name)
            except Exception as err:  # a broken observer never takes the framework down
                pm.load_errors.append((ep.name, f"{type(err).__name__}: {err}"))  # type: ignore[attr-defined]
        _manager = pm
    return _manager


def hook_load_errors() -> list[tuple[str, str]]:
    """(name, error) for every hook plugin that failed to load."""
    return list(getattr(plugin_manager(), "load_errors", []))
