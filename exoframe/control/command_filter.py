"""The master's hand-pose filter on the command path: what the slave is sent, not what the master controls.

Why: the exoskeleton's joint angles arrive quantised. The AIMech motors report position as 16 bits over
+-12.5 rad (DAMIAO) or +-12.57 rad (RobStride RS03) (``shared/reference/can-protocols.md``): one step is
3.81e-4 / 3.84e-4 rad, at 0.3-0.6 m from the shoulder 0.1-0.2 mm of hand. The reading's tick-to-tick jitter
then reaches the slave's reference, whose rate the slave impedance's damper ``D`` sees (``docs/control.md``,
"The command filter"). The simulated master's Gaussian encoder noise (``sim-exo`` ``noise_rad`` 1e-4 rad,
the quantisation error's own standard deviation step / sqrt(12) = 1.1e-4 rad) gives a jitter of the same size.

The filter: two first-order low-pass stages in series, each ``y(k) = y(k-1) + a (x(k) - y(k-1))`` with
``a = 1 - exp(-dt / tau)``: the sampled form of ``1 / (tau s + 1)^2`` (matched poles, both at
``exp(-dt / tau)``). Critically damped: a step never overshoots (the slave is never sent past where the hand
went). Its lag (the group delay at low frequency) is ``2 (1 - a) / a`` ticks, ``2 tau - dt`` s to first order in
``dt / tau``; its gain at ``f`` is ``1 / (1 + (2 pi f tau)^2)`` (continuous form). The orientation is the same
filter on the quaternion's components (sign-aligned, then normalised): for the small rotation within one lag
this equals filtering the rotation angle to second order in that angle.

Only the outgoing sample's ``ee_pos_m`` / ``ee_quat_xyzw`` pass through it (the pose mappings read those);
the master's own control law, envelope and trace keep the raw reading, and ``q_rad`` is sent unfiltered.
``tau = 0`` turns it off. The per-tick pass is compiled (``exoframe._kernels.command_filter``).
"""

from __future__ import annotations

import math

import numpy as np

from exoframe._kernels import command_filter as K
from exoframe._kernels.common import entry


def stage_gain(dt_s: float, tau_s: float) -> float:
    """``a = 1 - exp(-dt / tau)`` of one stage (1 for ``tau_s = 0``: pass through)."""
    return 1.0 if tau_s <= 0.0 else 1.0 - math.exp(-dt_s / tau_s)


def lag_s(dt_s: float, tau_s: float) -> float:
    """The filter's lag at low frequency (its group delay at DC), s: ``2 (1 - a) / a`` ticks."""
    a = stage_gain(dt_s, tau_s)
    return 2.0 * (1.0 - a) / a * dt_s


class CommandFilter:
    """The command path's pose filter (module docstring); :meth:`apply` once per accepted reading.

    Args:
        dt_s: the master's tick, s.
        tau_s: each stage's time constant, s (0: off; ``[teleop] command_filter_tau_s``).
    """

    def __init__(self, dt_s: float, tau_s: float) -> None:
        self.dt = float(dt_s)
        self.tau = float(tau_s)
        self.enabled = self.tau > 0.0
        self.a = stage_gain(self.dt, self.tau)
        self.state = np.zeros(K.SIZE)
        self._step = entry(K.filter_pose)

    @property
    def lag_s(self) -> float:
        """The lag at low frequency, s (0 when off)."""
        return lag_s(self.dt, self.tau) if self.enabled else 0.0

    def reset(self) -> None:
        """Forget the stages: the next reading passes through and fills them."""
        self.state.fill(0.0)

    def apply(self, pos_m: np.ndarray, quat_xyzw: np.ndarray) -> None:
        """Filter ``pos_m`` (3,) m and ``quat_xyzw`` (4,) in place (float64 arrays of those shapes, e.g. a
        :class:`~exoframe.messages.MasterSample`'s fields). Does nothing when off."""
        if self.enabled:
            self._step(pos_m, quat_xyzw, self.a, self.state)
