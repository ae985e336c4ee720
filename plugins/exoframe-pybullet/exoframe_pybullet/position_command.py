"""The per-tick arithmetic of a position command, compiled: clip to the joint limits, shift by one step.

pybullet's motor constraint ends a step at ``targetPosition + dt * targetVelocity`` (measured: a ramp is
otherwise tracked exactly one tick ahead), so the position handed to it is ``q - dt * dq``.
"""

from __future__ import annotations

import numba as nb

from exoframe._kernels.common import F1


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
