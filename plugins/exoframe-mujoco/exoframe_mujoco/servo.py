"""The joint servo's per-step arithmetic, compiled: the command's clipping and the two halves of
``tau = M(q) kd (v - dq) + bias + damping dq`` around MuJoCo's sparse ``mj_mulM``.

Each function is compiled for one explicit float64 signature; the ``*_fast`` names are their machine-code
entries (no dispatcher: a per-step call costs well under a microsecond, ``np.clip`` alone costs ~5 us). The
entries do not check types, so the slave checks the arrays it did not make itself.
"""

from __future__ import annotations

import numba as nb

F1 = nb.types.Array(nb.float64, 1, "A")


@nb.njit(nb.void(F1, F1, F1, F1, F1, F1, F1), cache=True, nogil=True, boundscheck=False)
def clip_command(q_rad, dq_rad_s, q_min_rad, q_max_rad, dq_max_rad_s, q_cmd, dq_cmd):
    """``q_cmd`` = ``q_rad`` clipped to [q_min, q_max]; ``dq_cmd`` = ``dq_rad_s`` clipped to +-dq_max (n,)."""
    for i in range(q_rad.shape[0]):
        x = q_rad[i]
        q_cmd[i] = q_min_rad[i] if x < q_min_rad[i] else (q_max_rad[i] if x > q_max_rad[i] else x)
        v = dq_rad_s[i]
        vm = dq_max_rad_s[i]
        dq_cmd[i] = -vm if v < -vm else (vm if v > vm else v)


@nb.njit(nb.void(F1, F1, F1, F1, F1, nb.float64, nb.float64, F1), cache=True, nogil=True, boundscheck=False)
def servo_acceleration(q_cmd, dq_cmd, q, dq, dq_max_rad_s, stiffness_per_s2, damping_per_s, acc):
    """``acc = kd (v - dq)``, ``v = dq_cmd + clip(kp / kd (q_cmd - q), +-dq_max)``, rad/s^2 (n,)."""
    ratio = stiffness_per_s2 / damping_per_s
    for i in range(q.shape[0]):
        v = ratio * (q_cmd[i] - q[i])
        vm = dq_max_rad_s[i]
        v = -vm if v < -vm else (vm if v > vm else v)
        acc[i] = damping_per_s * (v + dq_cmd[i] - dq[i])


@nb.njit(nb.void(F1, F1, F1, F1, F1, F1), cache=True, nogil=True, boundscheck=False)
def servo_torque(m_acc, bias, damping_nm_s_rad, dq, effort_max_nm, tau):
    """``tau = clip(m_acc + bias + damping dq, +-effort_max)``, N m (n,)."""
    for i in range(tau.shape[0]):
        t = m_acc[i] + bias[i] + damping_nm_s_rad[i] * dq[i]
        em = effort_max_nm[i]
        tau[i] = -em if t < -em else (em if t > em else t)


def _entry(fn):
    return fn.overloads[fn.signatures[0]].entry_point


clip_command_fast = _entry(clip_command)
servo_acceleration_fast = _entry(servo_acceleration)
servo_torque_fast = _entry(servo_torque)
