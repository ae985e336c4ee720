"""Validation of master readings before they are used by the control law or sent across the link.

:meth:`MasterSensorCheck.check` returns 0 for a credible reading or one of the integer codes below
(``exoframe.safety.faults.SENSOR_CODES`` maps them to fault code strings). It allocates nothing (the
per-joint pass is compiled: :mod:`exoframe._kernels.sensor_check`); the session turns a non-zero code into
a fault and the safe state, so a bad reading is never propagated into a command.
"""

from __future__ import annotations

import math

import numpy as np

from exoframe._kernels.common import entry, float64_shaped
from exoframe._kernels.sensor_check import (
    ARM_JUMP_MAX,
    ARM_LENGTH_JUMP,
    IMPOSSIBLE_VELOCITY,
    NONFINITE,
    OK,
    OUT_OF_RANGE,
    PAR_SIZE,
    SPEED_MAX,
    STEP_MAX,
    check_reading,
)
from exoframe.exo.geometry import FOREARM_RANGE_MM, UPPER_ARM_RANGE_MM

_ARM = (2,)  # arm lengths: upper arm, forearm


class MasterSensorCheck:
    """Checks one master reading per tick.

    Args:
        q_min_rad, q_max_rad: the joint range (7,), rad (from the exo model, or the ``[safety.sensor]``
            override).
        dt_s: tick period, s (for the position-step velocity check).
        margin_rad: allowed excursion past the range, rad.
        dq_impossible_rad_s: a speed no worn joint reaches; faster readings (or position steps implying
            them) are a sensor glitch, rad/s.
        arm_jump_max_m: largest credible change of an arm length between two readings, m.

    Attributes:
        last_code, last_joint: the most recent non-zero code and the joint (or arm segment) index.
    """

    def __init__(self, q_min_rad, q_max_rad, dt_s: float, margin_rad: float = math.radians(10.0),
                 dq_impossible_rad_s: float = math.radians(1000.0), arm_jump_max_m: float = 0.005) -> None:
        lo = np.asarray(q_min_rad, dtype=float)
        hi = np.asarray(q_max_rad, dtype=float)
        if lo.shape != hi.shape or lo.ndim != 1:
            raise ValueError(f"q_min_rad {lo.shape} and q_max_rad {hi.shape} must be 1-D of equal length")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo < hi)):
            raise ValueError(f"joint range needs finite q_min < q_max; got {lo.tolist()} / {hi.tolist()}")
        if not (dt_s > 0 and margin_rad >= 0 and dq_impossible_rad_s > 0 and arm_jump_max_m > 0):
            raise ValueError("dt_s, dq_impossible_rad_s, arm_jump_max_m must be > 0 and margin_rad >= 0")
        self.n = n = lo.shape[0]
        self._shape = (n,)
        self._par = np.zeros(PAR_SIZE)
        self._par[SPEED_MAX] = float(dq_impossible_rad_s)
        self._par[STEP_MAX] = float(dq_impossible_rad_s) * float(dt_s)
        self._par[ARM_JUMP_MAX] = float(arm_jump_max_m)
        # [lo; hi]: the joints (+margin), then the two arm segments (their range +10 mm)
        self._lim = np.array([[*(lo - margin_rad),
                               UPPER_ARM_RANGE_MM[0] * 1e-3 - 0.01, FOREARM_RANGE_MM[0] * 1e-3 - 0.01],
                              [*(hi + margin_rad),
                               UPPER_ARM_RANGE_MM[1] * 1e-3 + 0.01, FOREARM_RANGE_MM[1] * 1e-3 + 0.01]])
        self._prev = np.zeros(n + 2)
        self._prev[n:] = math.nan
        self._where = np.zeros(1, dtype=np.int64)
        self._no_arm = np.zeros(2)
        self._check = entry(check_reading)  # check() checks the arrays it is given
        self._primed = False
        self.last_code = OK
        self.last_joint = -1

    def reset(self) -> None:
        """Forget the previous reading (after a pause, so the first step is not judged a jump)."""
        self._primed = False
        self._prev[self.n:] = math.nan

    def check(self, q_rad: np.ndarray, dq_rad_s: np.ndarray, arm_lengths_m: np.ndarray | None = None) -> int:
        """0 if the reading is credible, else a code (``NONFINITE``, ``OUT_OF_RANGE``,
        ``IMPOSSIBLE_VELOCITY``, ``ARM_LENGTH_JUMP``). Arm lengths that are NaN mean "not sensed".
        A rejected reading does not become the reference for the next step check.
        """
        has_arm = arm_lengths_m is not None
        if not (float64_shaped(self._shape, q_rad, dq_rad_s) and (not has_arm or float64_shaped(_ARM, arm_lengths_m))):
            raise TypeError(f"the master reading must be float64 numpy arrays, q_rad and dq_rad_s of shape "
                            f"{self._shape} and arm_lengths_m of shape (2,), written in place")
        code = self._check(q_rad, dq_rad_s, arm_lengths_m if has_arm else self._no_arm, has_arm, self._par,
                           self._lim, self._prev, self._primed, self._where)
        if code:
            self.last_code = code
            self.last_joint = int(self._where[0])
            return code
        self._primed = True
        return OK

    def describe(self, code: int) -> str:
        """A message for the fault record of ``code`` (names the joint / segment)."""
        what = {NONFINITE: "non-finite reading", OUT_OF_RANGE: "reading outside the range (+margin)",
                IMPOSSIBLE_VELOCITY: "impossible velocity / position step", ARM_LENGTH_JUMP: "arm-length jump"}
        j = self.last_joint
        where = ("upper arm" if j == 7 else "forearm") if j >= 7 else f"joint {j}"
        return f"{what.get(code, f'code {code}')} at {where}"
