"""Framework-owned float64 arrays on the plugin-facing records (master/slave state, mapping result, feedback
input/output).

Each array lives in a private slot ``_<name>`` set once at construction and is exposed as a read-only
property: a plugin fills it in place (``state.q_rad[:] = ...``) and cannot rebind it, so the compiled passes
the stations call without type checks (``exoframe._kernels.common.entry``) always get the array the record
was built with, its dtype and shape fixed. Assigning a field its own array is a no-op: that is what an
augmented assignment such as ``out.tau_ff_nm *= k`` does after operating in place.

Reading goes through a C getter (``operator.attrgetter``, no Python frame), a few tens of ns more than a
plain slot; only an assignment runs Python code. A teleop tick reads ~55 of these fields.
"""

from __future__ import annotations

from operator import attrgetter

import numpy as np

_F64 = np.dtype(np.float64)


def array_field(name: str, doc: str, holder: str = "state") -> property:
    """A read-only property over the slot ``_<name>``; assigning raises :class:`AttributeError` naming the
    field and saying how to write it in place (``holder`` is how the message calls the record). Assigning the
    field's own array back is allowed: that is what an augmented assignment does after operating in place."""

    get = attrgetter("_" + name)

    def refuse(self, value) -> None:
        if value is get(self):  # an in-place operator (``out.tau_ff_nm *= k``) assigns the same array back
            return
        raise AttributeError(f"{type(self).__name__}.{name} is a framework-owned array and cannot be "
                             f"rebound; write into it in place: {holder}.{name}[:] = ...")

    return property(get, refuse, None, doc)


def owned_array(record: str, name: str, buf, shape: tuple, fill: float | np.ndarray) -> np.ndarray:
    """The array a record keeps under ``name``: ``buf`` when given (a framework-owned buffer another record
    shares; used as is, its values kept), after checking it is a float64 array of exactly ``shape``; else a
    new one of ``shape`` filled with ``fill``. Construction time only."""
    if buf is None:
        a = np.empty(shape)
        a[...] = fill
        return a
    if not isinstance(buf, np.ndarray) or buf.dtype != _F64 or buf.shape != shape:
        raise TypeError(f"{record}: {name} must be a float64 numpy array of shape {shape}, got "
                        f"{type(buf).__name__} {getattr(buf, 'dtype', '')} {getattr(buf, 'shape', '')}")
    return buf
