"""Argument helpers shared by commands."""

from __future__ import annotations

import json

#: the default ``--profile``: a name, found in the profiles dir or else among the shipped examples
DEFAULT_PROFILE = "demo"


def add_profile_args(p, required: bool = False) -> None:
    """``--profile NAME|PATH`` and ``--profiles-dir DIR``."""
    p.add_argument("--profile", required=required, default=None if required else DEFAULT_PROFILE,
                   help="profile name (the profiles dir, then the shipped examples) or path to a .toml file"
                        + ("" if required else f" (default: {DEFAULT_PROFILE}, shipped with exoframe)"))
    p.add_argument("--profiles-dir", default=None,
                   help="where named profiles live (default: $EXOFRAME_PROFILES_DIR or the user config dir)")


def parse_json_table(text: str | None, what: str) -> dict | None:
    """Parse a ``--*-config`` JSON object argument, with a clear error."""
    if text is None:
        return None
    try:
        v = json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f"{what}: not valid JSON ({err}); give an object like '{{\"key\": 1}}'") from None
    if not isinstance(v, dict):
        raise ValueError(f"{what}: expected a JSON object, got {type(v).__name__}")
    return v

