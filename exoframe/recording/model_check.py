"""A recording's joint names against the models that read it: a foreign name is refused in one line.

``record export``, ``replay`` and ``view`` rebuild the exo's and the slave's joints by name; a recording made with
another exo model (or edited, or from another tool) would otherwise fail deep inside with a ``KeyError``.
"""

from __future__ import annotations

from exoframe.exceptions import ExoframeError


class RecordingError(ExoframeError, ValueError):
    """A recording that cannot be read: one line naming the file and what is wrong
    (:class:`exoframe.recording.reader.RecordingError` is this class)."""


def check_model_joints(rec) -> None:
    """Raise :class:`~exoframe.recording.reader.RecordingError` naming the first joint of ``rec`` (a
    :class:`~exoframe.recording.reader.Recording`) that the exo model does not have, and the file."""
    from exoframe.exo.model import ExoModel

    recorded = rec.session.get("exo_joints")
    if recorded is None:
        return
    model = list(ExoModel.joint_names)
    for name in recorded:
        if name not in model:
            raise RecordingError(f"{rec.path}: joint {name!r} is not a joint of the exo model (its joints: "
                                 f"{', '.join(model)}); the recording was made with another model")
    if len(recorded) != len(model):
        missing = [n for n in model if n not in recorded]
        raise RecordingError(f"{rec.path}: joint {missing[0]!r} of the exo model is missing from the recording")


def missing_in_message(rec, name: str, channel: str):
    """The one-line error for a joint ``name`` the session lists but a ``channel`` message lacks."""
    return RecordingError(f"{rec.path}: joint {name!r} is missing from its {channel} messages (the recording's "
                          "joint names do not match its session record)")
