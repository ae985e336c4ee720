"""pluggy hook module (``exoframe.hooks`` entry point ``aimech``): adds the ``exoframe aimech`` tools."""

from __future__ import annotations

from exoframe.hooks import hookimpl


@hookimpl
def exoframe_add_commands(subparsers) -> None:
    """Add ``exoframe aimech scan|info|enable|disable|zero|monitor|set-id|load``."""
    from exoframe_aimech.cli import add_parser

    add_parser(subparsers)
