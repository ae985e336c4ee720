"""What every plugin has: a frozen pydantic ``Config`` and a name."""

from __future__ import annotations

from typing import ClassVar

from pydantic import BaseModel, ConfigDict


class PluginConfig(BaseModel):
    """Base of every plugin's configuration: frozen, unknown fields rejected.

    Plugins subclass it and give each field a description that carries its unit.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")


class Plugin:
    """Mixin shared by the four kinds: the class-level ``Config`` a profile's table is validated against."""

    Config: ClassVar[type[PluginConfig]] = PluginConfig
    #: set by the registry when loaded through an entry point
    plugin_name: ClassVar[str] = ""
