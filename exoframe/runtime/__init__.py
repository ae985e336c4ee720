"""The run-time layer: the two stations, building them from a profile, the tick loop and the trace.

The package-level API is what a script or a plugin's test uses to run a session::

    from exoframe.runtime import RunOptions, build_session
    session = build_session(profile, RunOptions(duration_s=2.0))
    session.run()

The names load on first use (PEP 562): importing a light submodule (``exoframe.runtime.realtime`` for the
CLI's option defaults) does not import the stations, numba's kernels and pinocchio.
"""

from __future__ import annotations

import importlib

__all__ = ["RunOptions", "Session", "build_session"]
_WHERE = {"build_session": "exoframe.runtime.build", "RunOptions": "exoframe.runtime.session",
          "Session": "exoframe.runtime.session"}


def __getattr__(name: str):
    if name in _WHERE:
        value = getattr(importlib.import_module(_WHERE[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'exoframe.runtime' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *__all__])
