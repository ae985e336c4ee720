"""The framework's arrays that plugins write into in place (device state, strategy output, robot state).

A station remembers each record's arrays once (:func:`own_arrays`) and, every tick, checks by identity that
the plugin did not replace one: a new array could have any dtype and shape, and the compiled passes check
neither. When one was replaced, :func:`put_back` restores the station's own (they hold the last values
written in place) and names the fields, for the fault the station records.
"""

from __future__ import annotations


def own_arrays(record, names: tuple[str, ...]) -> tuple:
    """The arrays ``record`` holds under ``names`` now (the station's own, to compare with each tick)."""
    return tuple(getattr(record, k) for k in names)


def put_back(record, names: tuple[str, ...], arrays: tuple) -> list[str]:
    """Restore every array of ``record`` that is no longer the one in ``arrays``; return the fields replaced."""
    replaced = [k for k, a in zip(names, arrays) if getattr(record, k) is not a]
    for k in replaced:
        setattr(record, k, arrays[names.index(k)])
    return replaced
