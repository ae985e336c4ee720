"""The per-tick arithmetic of a position command, compiled: clip to the joint limits, shift by one step.

pybullet's motor constraint ends a step at ``targetPosition + dt * targetVelocity`` (measured: a ramp is
otherwise tracked exactly one tick ahead), so the position handed to it is ``q - dt * dq``.

Compiled for one explicit signature (a float64 array of another dtype is a ``TypeError``, never a
recompile inside a tick); :data:`position_command_fast` is its machine-code entry, for the per-tick call.
"""

from __future__ import annotations

import numba as nb
import numpy as np

#: a 1-D float64 array, any layout
F1 = nb.types.Array(nb.float64, 1, "A")
_F64 = np.dtype(np.float64)


@nb.njit(nb.void(F1, F1, F1, F1, F1, nb.float64, F1, F1, F1), cache=True, nogil=True, boundscheck=False)
def position_command(q_rad, dq_rad_s, q_min_rad, q_max_rad, dq_max_rad_s, dt_s, q_cmd, dq_cmd, q_target):
    """``q_cmd`` = ``q_rad`` clipped to [q_min, q_max]; ``dq_cmd`` = ``dq_rad_s`` clipped to +-dq_max;
    ``q_target`` = ``q_cmd - dt_s * dq_cmd`` (what pybullet's POSITION_CONTROL is given). All (n,)."""
    for i in range(q_rad.shape[0]):
        x = q_rad[i]
        x = q_min_rad[i] if x < q_min_rad[i] else (q_max_rad[i] if x > q_max_rad[i] else x)
        v = dq_rad_s[i]
        vm = dq_max_rad_s[i]
        v = -vm if v < -vm else (vm if v > vm else v)
        q_cmd[i] = x
        dq_cmd[i] = v
        q_target[i] = x - dt_s * v


#: :func:`position_command` without numba's dispatcher, which resolves every argument's type on every call
#: (~0.3 us plus ~0.05 us an array here). The entry only unboxes by the one signature: it tells neither
#: float64 from int64 nor one shape from another, so the caller checks the arrays it did not make itself
#: (:func:`float64_vectors`).
position_command_fast = position_command.overloads[position_command.signatures[0]].entry_point


def float64_vectors(shape: tuple, a, b) -> bool:
    """True if ``a`` and ``b`` are both float64 numpy arrays of exactly ``shape``."""
    try:
        return a.dtype is _F64 and a.shape == shape and b.dtype is _F64 and b.shape == shape
    except AttributeError:  # not an array
        return False
