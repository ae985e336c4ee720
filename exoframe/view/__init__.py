"""The 3-D view in the browser (viser): a live session (``exoframe run --view``) or a recording.

An observer beside the loop, never in it: :class:`~exoframe.view.live.LiveView` serves and draws the scene
from its own process (:mod:`exoframe.view.view_process`), which reads the loop's latest state from a small
shared-memory block (:mod:`exoframe.view.feed`) into a :class:`~exoframe.view.frame.ViewFrame` at <= 30 Hz;
the page's one command is the e-stop, sent back on a pipe to the session's own e-stop path (source ``view``).
"""

from exoframe.view.frame import ViewFrame

__all__ = ["ViewFrame"]
