"""What every plugin has: a frozen pydantic ``Config`` and a name."""

from __future__ import annotations

import math
import numbers
from typing import ClassVar

from pydantic import BaseModel, ConfigDict

from exoframe.exceptions import ConfigError


def check_tick_period(context: object) -> None:
    """A plugin context's ``dt_s`` must be a finite period > 0 s (checked once here for every plugin kind)."""
    dt = context.dt_s
    if not (isinstance(dt, numbers.Real) and math.isfinite(dt) and dt > 0):
        raise ConfigError(f"{type(context).__name__}: dt_s must be a finite period > 0 s, got {dt!r}")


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
