"""Plugin registry: list plugins from package metadata, import only the one chosen.

Modelled on xarray's backend registry: :func:`list_plugins` reads entry points (no import), :func:`load_plugin`
imports one, and a plugin that fails to import is reported by name with its error without breaking the others.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib.metadata import EntryPoint

from pydantic import ValidationError

from exoframe.exceptions import PluginError
from exoframe.hooks import group_entry_points
from exoframe.kinds import BASES, GROUPS
from exoframe.profile import ProfileError, format_validation_error


@dataclass(frozen=True)
class PluginInfo:
    """One installed plugin as its metadata describes it (nothing imported)."""

    kind: str
    name: str
    value: str
    distribution: str
    version: str

    def as_dict(self) -> dict:
        """The plugin's metadata as a JSON-ready dict."""
        return {"name": self.name, "distribution": self.distribution, "version": self.version,
                "object": self.value}


def _singular(kind: str) -> str:
    return {"masters": "master", "slaves": "slave", "mappings": "mapping"}.get(kind, kind)


def _check_kind(kind: str) -> str:
    if kind not in GROUPS:
        raise PluginError(f"unknown plugin kind {kind!r}; kinds: {', '.join(GROUPS)}")
    return GROUPS[kind]


def _entry_points(kind: str) -> list[EntryPoint]:
    return sorted(group_entry_points(_check_kind(kind)), key=lambda ep: ep.name)


def list_plugins(kind: str) -> list[PluginInfo]:
    """The installed plugins of ``kind`` (``masters``, ``slaves``, ``mappings``, ``feedback``), from metadata."""
    out = []
    for ep in _entry_points(kind):
        dist = ep.dist
        out.append(PluginInfo(kind, ep.name, ep.value, dist.name if dist else "?", dist.version if dist else "?"))
    return out


def list_all() -> dict[str, list[PluginInfo]]:
    """Every kind's installed plugins."""
    return {kind: list_plugins(kind) for kind in GROUPS}


def load_plugin(kind: str, name: str) -> type:
    """Import and return the plugin class ``name`` of ``kind``.

    Raises :class:`PluginError` naming the installed alternatives when ``name`` is unknown, or the import
    error when the plugin is broken.
    """
    eps = [ep for ep in _entry_points(kind) if ep.name == name]
    if not eps:
        names = ", ".join(ep.name for ep in _entry_points(kind)) or "(none installed)"
        raise PluginError(f"no {_singular(kind)} plugin named {name!r}; installed {kind}: {names}")
    ep = eps[0]
    try:
        cls = ep.load()
    except Exception as err:
        raise PluginError(f"{_singular(kind)} plugin {name!r} ({ep.value}) failed to load: "
                          f"{type(err).__name__}: {err}") from err
    base = BASES[kind]
    if not (isinstance(cls, type) and issubclass(cls, base)):
        raise PluginError(f"{_singular(kind)} plugin {name!r} ({ep.value}) is not a {base.__name__} subclass")
    cls.plugin_name = name
    return cls


def check_loadable(kind: str) -> dict[str, str | None]:
    """Try to import every plugin of ``kind``: name -> None if it loads, else its error text."""
    out: dict[str, str | None] = {}
    for info in list_plugins(kind):
        try:
            load_plugin(kind, info.name)
            out[info.name] = None
        except PluginError as err:
            out[info.name] = str(err)
    return out


def make_config(kind: str, cls: type, config: dict, source: str = "profile", where: str | None = None):
    """Validate a plugin's config table against its ``Config``; errors name the field, the plugin and where
    the values came from: ``where`` (e.g. ``"--slave-config"``), else ``<source> [plugins.<kind>.config]``."""
    try:
        return cls.Config.model_validate(config or {})
    except ValidationError as err:
        others = ", ".join(p.name for p in list_plugins(kind))
        where = where or f"{source} [plugins.{_singular(kind)}.config]"
        raise ProfileError(format_validation_error(f"{where} for {_singular(kind)} plugin {cls.plugin_name!r}", err)
                           + f"\n(installed {kind}: {others})") from None


def check_profile_plugins(profile, source: str = "profile") -> None:
    """Check that every plugin ``profile`` chooses is installed, loads and accepts its config table.

    The profile's own tables (``safety``, ``control``, ...) were validated when it was loaded; this is the
    deep check ``exoframe profile validate`` adds. Raises :class:`~exoframe.profile.ProfileError` with one
    line per bad choice, ``<source>: [plugins.<kind>] <error>``.
    """
    problems = []
    for kind in ("masters", "slaves", "mappings", "feedback"):
        key = _singular(kind)
        choice = getattr(profile.plugins, key)
        try:
            cls = load_plugin(kind, choice.name)
            make_config(kind, cls, choice.config, source)
        except (PluginError, ProfileError) as err:
            problems.append(f"{source}: [plugins.{key}] {err}")
            continue
        why = profile.safety.slave.missing_normal(cls, choice.name) if kind == "slaves" else None
        if why:
            problems.append(f"{source}: {why}")
    if problems:
        raise ProfileError("\n".join(problems))
