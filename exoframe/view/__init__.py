"""The 3-D view in the browser (viser): a live session (``exoframe run --view``) or a recording.

An observer beside the loop, never in it: :class:`~exoframe.view.live.LiveView` runs its own thread that
copies the stations' latest records into a :class:`~exoframe.view.frame.ViewFrame` at <= 30 Hz and draws
it; the page's one command is the e-stop, through the session's own e-stop path (source ``view``).
"""

from exoframe.view.frame import ViewFrame

__all__ = ["ViewFrame"]
