"""The run-time layer: the two stations, building them from a profile, the tick loop and the trace.

The package-level API is what a script or a plugin's test uses to run a session::

    from exoframe.runtime import RunOptions, build_session
    session = build_session(profile, RunOptions(duration_s=2.0))
    session.run()
"""

from exoframe.runtime.build import build_session
from exoframe.runtime.session import RunOptions, Session

__all__ = ["RunOptions", "Session", "build_session"]
