"""A run's output directory: checked before anything starts, cleared of the previous run, written atomically.

* :func:`prepare_out_dir` runs before any plugin is built or motor enabled: it creates the directory, proves
  it writable (writes and removes a probe file) and removes the files a previous run left there
  (:data:`RUN_FILES`, nothing else), so a run into an existing directory never leaves two runs' files side by
  side: after a crash or a kill the directory holds this run's streamed ``trace.csv`` prefix and nothing older.
* :func:`write_text_atomic` / :func:`write_json_atomic` write a temp file in the same directory, fsync it and
  ``os.replace`` it over the target: a reader sees the old file or the whole new one, never a partial one.
* :func:`json_safe` turns non-finite floats into ``null`` and numpy scalars/arrays into plain values, so the
  JSON exoframe writes never contains a bare ``NaN`` / ``Infinity`` (which strict parsers reject).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from exoframe.exceptions import ConfigError
from exoframe.profile import atomic_write_text

#: the files a run writes into its output directory (and removes from it before it starts)
RUN_FILES = ("summary.json", "report.md", "trace.csv", "tracking.png", "master.png", ".trace.f64", "run.mcap")


def prepare_out_dir(path: str | Path, what: str = "--out") -> Path:
    """Create ``path``, check it is a writable directory, remove a previous run's :data:`RUN_FILES`.

    Args:
        path: the output directory.
        what: how the caller names the setting in errors (the CLI flag).

    Returns:
        The directory.

    Raises:
        ConfigError: naming ``what``, the path and why it cannot hold the run's files.
    """
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise ConfigError(f"{what} {out}: exists and is not a directory; give a directory (created if missing)")\
            from None
    except OSError as err:
        raise ConfigError(f"{what} {out}: cannot create the output directory ({err.strerror or err}); give a "
                          "directory that can be created and written") from None
    if not out.is_dir():
        raise ConfigError(f"{what} {out}: exists and is not a directory; give a directory (created if missing)")
    try:
        fd, probe = tempfile.mkstemp(prefix=".probe-", dir=out)
        os.write(fd, b"probe")
        os.close(fd)
        os.remove(probe)
    except OSError as err:
        raise ConfigError(f"{what} {out}: the directory is not writable ({err.strerror or err}); give a "
                          "writable directory") from None
    for name in RUN_FILES:
        try:
            (out / name).unlink()
        except FileNotFoundError:
            pass
        except OSError as err:
            raise ConfigError(f"{what} {out}: cannot remove the previous run's {name} ({err.strerror or err})")\
                from None
    return out


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (the profile saver's temp file, fsync and rename); returns ``path``."""
    atomic_write_text(path, text)
    return Path(path)


def json_safe(obj):
    """``obj`` with non-finite floats as None, numpy scalars and arrays as plain Python values."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _json_default(o):
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def dumps_json(doc) -> str:
    """``doc`` as indented JSON (non-finite floats as null, never a bare NaN), with a final newline."""
    return json.dumps(json_safe(doc), indent=2, allow_nan=False, default=_json_default) + "\n"


def write_json_atomic(path: str | Path, doc) -> Path:
    """Write ``doc`` as JSON (:func:`dumps_json`) to ``path`` atomically (:func:`write_text_atomic`)."""
    return write_text_atomic(path, dumps_json(doc))
