"""The errors exoframe raises: one base, :class:`ExoframeError`, and the families a caller catches.

Every exception class the library (and each in-tree plugin) defines derives from :class:`ExoframeError`, so
``except ExoframeError`` catches whatever exoframe raised on purpose. Each family also keeps the builtin base
its errors always had (a :class:`ConfigError` is a ``ValueError``, a :class:`PluginError` a ``LookupError``, a
:class:`StartupError` a ``RuntimeError``), so existing ``except ValueError`` callers keep working.

Families defined in their own modules and based here: ``exoframe.profile.ProfileError`` (:class:`ConfigError`;
a bad ``[safety]`` or ``[control]`` table is one, naming the file and the field), ``exoframe.messages.MessageError``,
``exoframe.link.zenoh_config.LinkConfigError`` and ``exoframe.link.security.SecurityError``
(:class:`LinkError`), ``exoframe.calibration.rheostat.CalibrationError`` (:class:`ExoframeError`, ``ValueError``).

This module imports nothing from exoframe, so any module (and any plugin) can import it.
"""

from __future__ import annotations

__all__ = [
    "ExoframeError", "ConfigError", "PluginError", "LinkError", "StartupError",
    "ConformanceError",
]


class ExoframeError(Exception):
    """Base of every error exoframe raises on purpose; the message says what is wrong and what is allowed."""


class ConfigError(ExoframeError, ValueError):
    """A setting that cannot be used (a profile table, a plugin's config, a command-line option); the message
    names the setting and what is allowed."""


class PluginError(ExoframeError, LookupError):
    """An unknown, broken or ill-configured plugin; the message lists what is installed."""


class LinkError(ExoframeError):
    """The link between the stations: a malformed record, a bad link setting or security configuration."""


class StartupError(ExoframeError, RuntimeError):
    """A device or robot that cannot be brought up (``start()``); the message names the part and why."""


class ConformanceError(ExoframeError, AssertionError):
    """A plugin broke its kind's contract (raised by the :mod:`exoframe.testing` kits); the message names the
    plugin and the broken part of the contract. An ``AssertionError``, so test runners report it as a failure."""
