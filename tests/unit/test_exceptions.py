"""Every exception class exoframe (and each installed in-tree plugin) defines derives from ExoframeError, and
keeps the builtin base its callers catch."""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import pkgutil
from pathlib import Path

import pytest

import exoframe
from exoframe import exceptions as E

ROOT = Path(__file__).resolve().parents[2]


def plugin_packages() -> list[str]:
    """The package of every plugins/*/ distribution that is installed here."""
    names = sorted(init.parent.name for init in ROOT.glob("plugins/*/*/__init__.py") if init.parent.name != "tests")
    return [n for n in names if importlib.util.find_spec(n) is not None]


def modules_of(package: str):
    pkg = importlib.import_module(package)
    yield pkg
    for info in pkgutil.walk_packages(pkg.__path__, prefix=f"{package}."):
        yield importlib.import_module(info.name)


def exception_classes(package: str) -> list[type]:
    found = []
    for mod in modules_of(package):
        for _, obj in inspect.getmembers(mod, inspect.isclass):
            # warnings are issued, not raised: they keep the Warning hierarchy
            if issubclass(obj, BaseException) and not issubclass(obj, Warning) and obj.__module__ == mod.__name__:
                found.append(obj)
    return found


@pytest.mark.parametrize("package", ["exoframe", *plugin_packages()])
def test_every_exception_class_derives_from_exoframe_error(package):
    classes = exception_classes(package)
    if package == "exoframe":
        assert len(classes) >= 10  # the walk found the package's errors (not an empty walk passing)
    # a signal's interruption stays a KeyboardInterrupt (exoframe.runtime.signals.StartupInterrupted): no
    # ``except Exception`` in start-up code may swallow it
    bad = [f"{c.__module__}.{c.__qualname__}" for c in classes
           if not issubclass(c, E.ExoframeError) and not issubclass(c, KeyboardInterrupt)]
    assert not bad, f"exception classes not based on exoframe.exceptions.ExoframeError: {bad}"


def test_the_families_keep_their_builtin_bases():
    from exoframe.calibration.rheostat import CalibrationError
    from exoframe.link.security import SecurityError
    from exoframe.link.zenoh_config import LinkConfigError
    from exoframe.messages import MessageError
    from exoframe.profile import ProfileError
    from exoframe.registry import PluginError

    assert PluginError is E.PluginError  # one class, two homes
    for cls, builtin in [(E.ConfigError, ValueError),
                         (E.PluginError, LookupError), (E.StartupError, RuntimeError),
                         (E.ConformanceError, AssertionError), (ProfileError, ValueError),
                         (CalibrationError, ValueError),
                         (MessageError, ValueError), (LinkConfigError, ValueError), (SecurityError, ValueError)]:
        assert issubclass(cls, E.ExoframeError) and issubclass(cls, builtin), cls
    for cls in (ProfileError, LinkConfigError, SecurityError):
        assert issubclass(cls, E.ConfigError), cls
    for cls in (MessageError, LinkConfigError, SecurityError):
        assert issubclass(cls, E.LinkError), cls


def test_user_facing_raise_sites_raise_the_families():
    from exoframe.clock import make_clock
    from exoframe.kinds.slave import SlaveContext

    with pytest.raises(E.ConfigError, match="unknown clock 'wall'; allowed: sim, real"):
        make_clock("wall", 500.0)
    with pytest.raises(E.ConfigError, match="dt_s must be a finite period > 0 s"):
        SlaveContext(dt_s=0.0)
    with pytest.raises(ValueError):  # still a ValueError for callers that catch that
        make_clock("sim", -1.0)


def test_exceptions_module_imports_nothing_of_exoframe():
    import ast

    tree = ast.parse(Path(E.__file__).read_text())
    names = [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    names += [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    assert not [n for n in names if n.split(".")[0] == "exoframe"]
    assert exoframe  # the package itself imports
