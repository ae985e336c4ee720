"""pluggy hook module (``exoframe.hooks`` entry point ``aimech``): adds the ``exoframe aimech`` tools and the
``aimech`` benchmark of ``exoframe bench``."""

from __future__ import annotations

from exoframe.hooks import hookimpl


@hookimpl
def exoframe_add_commands(subparsers) -> None:
    """Add ``exoframe aimech scan|info|enable|disable|zero|monitor|set-id|load``."""
    from exoframe_aimech.cli_parser import add_parser

    add_parser(subparsers)


@hookimpl
def exoframe_benchmarks() -> list:
    """``exoframe bench``'s ``aimech`` entry: codec, one 7-motor bus cycle, the driver's own per-tick cost against
    the simulator in its own process, and the bus load."""

    def run(n: int) -> dict:
        from exoframe_aimech.bench import bench_aimech  # imported when the benchmark runs, not by the hook

        return bench_aimech(n)

    return [("aimech", run)]
