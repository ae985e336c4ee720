"""The live view's episode buttons (``exoframe run --episodes N --view``): LeRobot's three record-loop keys
as buttons on the page, each sending one message on the view's channel to the loop's process
(:class:`~exoframe.view.live.LiveView` calls the episode loop's action for it, :mod:`exoframe.runtime.episodes`).
"""

from __future__ import annotations

#: button label -> (message on the channel, hint)
BUTTONS = {"End episode": (b"episode:end", "end the episode (or the reset) now: right arrow or n"),
           "Re-record": (b"episode:rerecord", "discard this attempt (in a reset: the episode just ended): left "
                                              "arrow or r"),
           "Stop collecting": (b"episode:stop", "keep the episode under way and end the session: Esc or q")}


def add_episode_buttons(server, channel) -> list:
    """The three buttons on ``server``'s GUI, each sending its message on ``channel`` (viser's thread)."""
    out = []
    for label, (msg, hint) in BUTTONS.items():
        b = server.gui.add_button(label, hint=hint)

        def send(_event, msg=msg) -> None:
            try:
                channel.send_bytes(msg)
            except OSError:  # the loop's process is gone
                pass
        b.on_click(send)
        out.append(b)
    return out


def view_actions(loop) -> dict:
    """Message -> the episode loop's action, for :class:`~exoframe.view.live.LiveView` (None: no loop)."""
    if loop is None:
        return {}
    return {b"episode:end": loop.end_early, b"episode:rerecord": loop.rerecord, b"episode:stop": loop.stop}
