"""Validation of master readings before they are used by the control law or sent across the link.

:meth:`MasterSensorCheck.check` returns 0 for a credible reading or one of the integer codes below
(``exoframe.safety.faults.SENSOR_CODES`` maps them to fault code strings). It allocates nothing beyond
two 7-float lists; the session turns a non-zero code into a fault and the safe state, so a bad reading is
never propagated into a command.
"""

from __future__ import annotations

import math

import numpy as np

from exoframe.exo.geometry import FOREARM_RANGE_MM, UPPER_ARM_RANGE_MM

OK = 0
NONFINITE = 1
OUT_OF_RANGE = 2
IMPOSSIBLE_VELOCITY = 3
ARM_LENGTH_JUMP = 4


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
        self.n = lo.shape[0]
        self._lo = (lo - margin_rad).tolist()
        self._hi = (hi + margin_rad).tolist()
        self._vmax = float(dq_impossible_rad_s)
        # a position step bigger than this between consecutive ticks implies an impossible speed
        self._step_max = float(dq_impossible_rad_s) * float(dt_s)
        self._jump = float(arm_jump_max_m)
        self._arm_lo = (UPPER_ARM_RANGE_MM[0] * 1e-3 - 0.01, FOREARM_RANGE_MM[0] * 1e-3 - 0.01)
        self._arm_hi = (UPPER_ARM_RANGE_MM[1] * 1e-3 + 0.01, FOREARM_RANGE_MM[1] * 1e-3 + 0.01)
        self._zeros = np.zeros(self.n)
        self._q_prev = [0.0] * self.n
        self._arm_prev = [math.nan, math.nan]
        self._primed = False
        self.last_code = OK
        self.last_joint = -1

    def reset(self) -> None:
        """Forget the previous reading (after a pause, so the first step is not judged a jump)."""
        self._primed = False
        self._arm_prev[0] = self._arm_prev[1] = math.nan

    def _bad(self, code: int, joint: int) -> int:
        self.last_code = code
        self.last_joint = joint
        return code

    def check(self, q_rad: np.ndarray, dq_rad_s: np.ndarray, arm_lengths_m: np.ndarray | None = None) -> int:
        """0 if the reading is credible, else a code (``NONFINITE``, ``OUT_OF_RANGE``,
        ``IMPOSSIBLE_VELOCITY``, ``ARM_LENGTH_JUMP``). Arm lengths that are NaN mean "not sensed".
        A rejected reading does not become the reference for the next step check.
        """
        z = self._zeros
        if not math.isfinite(float(np.dot(q_rad, z)) + float(np.dot(dq_rad_s, z))):
            for i in range(self.n):
                if not (math.isfinite(q_rad[i]) and math.isfinite(dq_rad_s[i])):
                    return self._bad(NONFINITE, i)
        q = q_rad.tolist()
        dq = dq_rad_s.tolist()
        lo, hi, vmax, step, prev = self._lo, self._hi, self._vmax, self._step_max, self._q_prev
        primed = self._primed
        for i in range(self.n):
            x = q[i]
            if x < lo[i] or x > hi[i]:
                return self._bad(OUT_OF_RANGE, i)
            if abs(dq[i]) > vmax:
                return self._bad(IMPOSSIBLE_VELOCITY, i)
            if primed and abs(x - prev[i]) > step:
                return self._bad(IMPOSSIBLE_VELOCITY, i)
        if arm_lengths_m is not None:
            ap = self._arm_prev
            for k in range(2):
                L = float(arm_lengths_m[k])
                if L != L:  # NaN: not sensed
                    continue
                if not math.isfinite(L):
                    return self._bad(NONFINITE, 7 + k)
                if L < self._arm_lo[k] or L > self._arm_hi[k]:
                    return self._bad(OUT_OF_RANGE, 7 + k)
                if ap[k] == ap[k] and abs(L - ap[k]) > self._jump:
                    return self._bad(ARM_LENGTH_JUMP, 7 + k)
            for k in range(2):
                ap[k] = float(arm_lengths_m[k])
        for i in range(self.n):
            prev[i] = q[i]
        self._primed = True
        return OK

    def describe(self, code: int) -> str:
        """A message for the fault record of ``code`` (names the joint / segment)."""
        what = {NONFINITE: "non-finite reading", OUT_OF_RANGE: "reading outside the range (+margin)",
                IMPOSSIBLE_VELOCITY: "impossible velocity / position step", ARM_LENGTH_JUMP: "arm-length jump"}
        j = self.last_joint
        where = ("upper arm" if j == 7 else "forearm") if j >= 7 else f"joint {j}"
        return f"{what.get(code, f'code {code}')} at {where}"
