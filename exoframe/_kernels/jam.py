"""The compiled (numba) pass of :mod:`exoframe.safety.jam`: the jam detector's per-tick timers.

:func:`jam_timers` is :meth:`exoframe.safety.jam.JamDetector.update`'s arithmetic: per joint, a stall timer
(commanded torque high -- or unknown -- while the joint does not move and its tracking error stays large;
restarted while the error shrinks) and two model-mismatch timers (measured minus model torque beyond a
threshold; NaN never counts): one for the mismatch alone (``MISMATCH_TIME``) and one for the mismatch while the
joint does not move (``STILL_MISMATCH_TIME``, shorter: the torque goes into something rigid). Timers hold the
start time, NaN when idle.

``joints`` (:data:`JOINT_ROWS`, n) is the per-joint table: the thresholds ``TORQUE_HIGH``, ``MISMATCH``
(N m, constant) and the timers ``STALL_START`` (s), ``STALL_ERROR`` (rad, the error when the stall timer
started), ``MISMATCH_START`` (s), ``STILL_MISMATCH_START`` (s), read and written. ``sc`` (:data:`SC_SIZE`,) =
[``STILL_SPEED`` (rad/s), ``TRACKING_ERROR`` (rad), ``STALL_TIME`` (s), ``MISMATCH_TIME`` (s),
``STILL_MISMATCH_TIME`` (s)]. ``inputs`` says which optional torques
were given (``HAS_TAU_CMD``, ``HAS_MISMATCH`` bits). Returns 0, 1 (stall) or 2 (mismatch), the joint in
``where[0]``.
"""

from __future__ import annotations

import math

import numba as nb

from exoframe._kernels.common import F1, F2, I1

OK, STALL, MISMATCH = 0, 1, 2
#: rows of ``joints``
TORQUE_HIGH, MISMATCH_NM, STALL_START, STALL_ERROR, MISMATCH_START, STILL_MISMATCH_START = range(6)
JOINT_ROWS = 6
#: entries of ``sc``
STILL_SPEED, TRACKING_ERROR, STALL_TIME, MISMATCH_TIME, STILL_MISMATCH_TIME = range(5)
SC_SIZE = 5
#: bits of ``inputs``: the commanded torque is known; the measured and model torques are given
HAS_TAU_CMD, HAS_MISMATCH = 1, 2


@nb.njit(nb.int64(nb.float64, F1, F1, F1, F1, F1, F1, nb.int64, F2, F1, I1), cache=True, nogil=True,
         boundscheck=False)
def jam_timers(t_s, q, dq, q_d, tau_cmd, tau_meas, tau_model, inputs, joints, sc, where):
    """Advance the timers at ``t_s`` (see the module docstring)."""
    n = q.shape[0]
    has_tau = (inputs & HAS_TAU_CMD) != 0
    for i in range(n):
        err = abs(q_d[i] - q[i])
        high = (not has_tau) or abs(tau_cmd[i]) >= joints[TORQUE_HIGH, i]
        if high and abs(dq[i]) < sc[STILL_SPEED] and err >= sc[TRACKING_ERROR]:
            if joints[STALL_START, i] != joints[STALL_START, i]:  # NaN: the condition starts now
                joints[STALL_START, i] = t_s
                joints[STALL_ERROR, i] = err
            elif err < joints[STALL_ERROR, i] - sc[TRACKING_ERROR]:  # shrinking: the joint gets there after all
                joints[STALL_START, i] = t_s
                joints[STALL_ERROR, i] = err
            elif t_s - joints[STALL_START, i] >= sc[STALL_TIME]:
                where[0] = i
                return STALL
        else:
            joints[STALL_START, i] = math.nan
    if inputs & HAS_MISMATCH:
        for i in range(n):
            d = tau_meas[i] - tau_model[i]
            if d == d and abs(d) >= joints[MISMATCH_NM, i]:
                if joints[MISMATCH_START, i] != joints[MISMATCH_START, i]:
                    joints[MISMATCH_START, i] = t_s
                elif t_s - joints[MISMATCH_START, i] >= sc[MISMATCH_TIME]:
                    where[0] = i
                    return MISMATCH
                if abs(dq[i]) < sc[STILL_SPEED]:  # the torque moves nothing: the shorter timer
                    if joints[STILL_MISMATCH_START, i] != joints[STILL_MISMATCH_START, i]:
                        joints[STILL_MISMATCH_START, i] = t_s
                    elif t_s - joints[STILL_MISMATCH_START, i] >= sc[STILL_MISMATCH_TIME]:
                        where[0] = i
                        return MISMATCH
                else:
                    joints[STILL_MISMATCH_START, i] = math.nan
            else:
                joints[MISMATCH_START, i] = math.nan
                joints[STILL_MISMATCH_START, i] = math.nan
    return OK
