"""Deep profile validation: the plugin choices exist and their config tables, and the subsystem tables
(``safety``, ``control``), validate — what ``exoframe profile validate`` and session start-up check."""

from __future__ import annotations

import importlib

from exoframe.profile import Profile, ProfileError

#: subsystem tables and the functions that validate them: (profile attribute, module, function)
SUBSYSTEM_VALIDATORS = (
    ("safety", "exoframe.safety.config", "safety_config_from_dict"),
    ("control", "exoframe.control.config", "control_config_from_dict"),
)


def check_profile_deep(profile: Profile, source: str = "profile") -> None:
    """Raise :class:`ProfileError` naming the table, field and allowed values of the first problem."""
    from exoframe import registry

    problems = []
    for kind in ("masters", "slaves", "mappings", "feedback"):
        choice = getattr(profile.plugins, kind.rstrip("s"))
        try:
            cls = registry.load_plugin(kind, choice.name)
            registry.make_config(kind, cls, choice.config, source)
        except (registry.PluginError, ProfileError) as err:
            problems.append(f"{source}: [plugins.{kind.rstrip('s')}] {err}")
    for attr, module, func in SUBSYSTEM_VALIDATORS:
        try:
            fn = getattr(importlib.import_module(module), func)
        except (ImportError, AttributeError):
            continue
        try:
            fn(getattr(profile, attr), f"{source} [{attr}]")
        except ValueError as err:
            problems.append(str(err))
    if problems:
        raise ProfileError("\n".join(problems))
