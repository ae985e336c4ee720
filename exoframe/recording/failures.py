"""Output writes that failed (a full disk, a read-only mount): ``recording_failed``, naming the file and errno.

A failed write never ends a run from inside the control loop, and never stops the other outputs: the trace's
spill write in the loop hands its error to :meth:`RecordingFailures.add` (the session then raises the
``recording_failed`` fault, and the stations go to their safe state unless the profile's
``[safety.recording] on_failure = "run_on"`` says to run on without recording), and every file written after
the run (``trace.csv``, the plots, ``report.md``, ``summary.json``) is written inside :meth:`RecordingFailures.guard`,
so the next one is still tried. ``exoframe run`` exits with code 1 when any write failed.
"""

from __future__ import annotations

import errno as errno_mod
import os
from contextlib import contextmanager
from pathlib import Path


class RecordingFailures:
    """The failed writes of one run, in order: ``{"file", "errno", "errno_name", "error"}`` each."""

    def __init__(self) -> None:
        self.records: list[dict] = []

    def __bool__(self) -> bool:
        return bool(self.records)

    def add(self, path, err: BaseException) -> dict:
        """Record that writing ``path`` failed with ``err``; returns the record (its ``message`` for a fault)."""
        no = getattr(err, "errno", None)
        name = errno_mod.errorcode.get(no, "") if no is not None else ""
        why = getattr(err, "strerror", None) or str(err)
        rec = {"file": str(path), "errno": no, "errno_name": name, "error": f"{type(err).__name__}: {err}",
               "message": f"writing {path} failed: [{name or 'errno ' + str(no)}] {why}"}
        self.records.append(rec)
        return rec

    @contextmanager
    def guard(self, path: str | os.PathLike | Path):
        """Run the block that writes ``path``; an ``OSError`` in it is recorded, not raised."""
        try:
            yield
        except OSError as err:
            self.add(path, err)
