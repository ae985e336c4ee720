"""The ``replay`` master device: plays a recorded operator's joint angles and arm lengths at their recorded
times through the normal master station (sensor check, exo model, feedback, envelope all run), and ends the
session after the recording's last reading (:attr:`~exoframe.kinds.master.MasterDevice.finished`).

Tick ``k`` of the replay (``k`` periods after its first read) gets the last recorded reading at or before the
recording's first time plus the same offset, so a recording replayed at its own rate gives each tick its own
recorded reading, and at another rate the reading held since. The torque the station writes goes nowhere.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from exoframe.kinds.base import PluginConfig
from exoframe.kinds.master import MasterContext, MasterDevice, MasterState


class ReplayMaster(MasterDevice):
    """A recorded operator. Declares arm-length sensing when the recording has sensed arm lengths."""

    has_hardware_estop = False

    class Config(PluginConfig):
        """Which recording to play."""

        file: str = Field(description="the exoframe recording (an MCAP file, e.g. runs/demo/run.mcap) to replay")

    def __init__(self, config: "ReplayMaster.Config", context: MasterContext) -> None:
        from exoframe_replay.recorded_operator import load_recorded_operator

        super().__init__(config, context)
        self.recording = rec = load_recorded_operator(config.file)
        self.senses_arm_length = bool(np.isfinite(rec.arm_lengths_m).all())
        self._t = rec.t_s
        self._n = len(rec.t_s)
        self._tol_s = 0.5 * context.dt_s  # recorded and replayed times are equal up to float rounding
        self._i = -1
        self._t0 = None
        self.finished = False

    def start(self) -> None:
        """Rewind to the recording's first reading."""
        self._i = -1
        self._t0 = None
        self.finished = False

    def read(self, t_s: float, state: MasterState) -> None:
        """The recorded reading for ``t_s`` (s, relative to the first read); ``finished`` after the last."""
        if self._t0 is None:
            self._t0 = t_s
        rel = t_s - self._t0 + self._t[0] + self._tol_s
        i, t, n = self._i, self._t, self._n
        while i + 1 < n and t[i + 1] <= rel:
            i += 1
        if i < 0:
            i = 0
        self._i = i
        rec = self.recording
        np.copyto(state.q_rad, rec.q_rad[i])
        np.copyto(state.dq_rad_s, rec.dq_rad_s[i])
        np.copyto(state.passive, rec.passive[i])
        np.copyto(state.arm_lengths_m, rec.arm_lengths_m[i])
        if i == n - 1:
            self.finished = True

    def write(self, tau_nm: np.ndarray) -> None:
        """Nothing to drive: a recording has no motors."""

    def safe_stop(self) -> None:
        """Nothing to stop."""
