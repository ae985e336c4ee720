"""Joint-space mapping for slaves kinematically similar to the exoskeleton: q_s[i] = sign_i q_h[map_i] + offset_i.

In ``relative`` mode (default) the copy is about the latched reference, q_s = q_s0 + sign (q_h - q_h0), so the
slave does not jump at engage; in absolute mode it is sign q_h + offset. Targets are clipped to the slave's
joint limits; ``reached`` is False and ``residual_rad`` the largest clip whenever a joint had to be clipped.
The end-effector target reported is the forward kinematics of the (clipped) joint target.
"""

from __future__ import annotations

import time

import numpy as np
from pydantic import Field

from exoframe.kinds.base import PluginConfig
from exoframe.kinds.mapping import Mapping, MappingContext, MappingResult
from exoframe.kinematics.arm_model import ArmModel

N_MASTER = 7


class JointCopyConfig(PluginConfig):
    """Joint map from master joints to slave joints."""

    joint_map: list[int] | None = Field(default=None, description="for each slave joint, the master joint index "
                                        "0-6 it copies (default: 0, 1, 2, ... for the slave's joints)")
    signs: list[float] | None = Field(default=None, description="per slave joint, +1 or -1 (default all +1)")
    offsets_rad: list[float] | None = Field(default=None, description="per slave joint offset, rad (absolute mode)")
    relative: bool = Field(default=True, description="copy joint motion relative to the engage reference")


class JointCopyMapping(Mapping):
    """Copy (mapped, signed, offset) master joints to the slave, within the slave's joint limits."""

    Config = JointCopyConfig

    def __init__(self, config: JointCopyConfig, context: MappingContext) -> None:
        super().__init__(config, context)
        slave = context.slave
        n = len(slave.joint_names)
        self.n = n
        jm = list(config.joint_map) if config.joint_map is not None else list(range(min(n, N_MASTER)))
        if len(jm) != n:
            raise ValueError(f"joint-copy: joint_map has {len(jm)} entries; the slave has {n} joints "
                             f"{slave.joint_names} (give one master index 0-{N_MASTER - 1} per slave joint)")
        bad = [j for j in jm if not 0 <= j < N_MASTER]
        if bad:
            raise ValueError(f"joint-copy: joint_map entries {bad} are not master joints; allowed 0-{N_MASTER - 1}")
        self.joint_map = np.array(jm, dtype=np.intp)
        self.signs = self._per_joint(config.signs, 1.0, "signs")
        if not np.all(np.abs(self.signs) == 1.0):
            raise ValueError(f"joint-copy: signs must be +1 or -1, got {list(self.signs)}")
        self.offsets = self._per_joint(config.offsets_rad, 0.0, "offsets_rad")
        self.q_min = np.asarray(slave.q_min_rad, dtype=float)
        self.q_max = np.asarray(slave.q_max_rad, dtype=float)
        self.arm = ArmModel.from_slave(slave)
        import pinocchio as pin

        self._pin = pin
        self._inv_dt = 1.0 / float(context.dt_s)
        self._base = np.zeros(n)  # q_s0 - sign q_h0 (relative) or the offsets (absolute)
        self._q_raw = np.zeros(n)
        self._q_prev = np.zeros(n)
        self._latched = False

    def _per_joint(self, v, default: float, name: str) -> np.ndarray:
        if v is None:
            return np.full(self.n, default)
        if len(v) != self.n:
            raise ValueError(f"joint-copy: {name} has {len(v)} entries; the slave has {self.n} joints")
        return np.array(v, dtype=float)

    def reset(self, sample, slave_state) -> None:
        """Latch q_s0 and q_h0 (relative mode) and warm the velocity estimate."""
        qh = np.asarray(sample.q_rad)[self.joint_map]
        q_s = slave_state.q_rad[: self.n]
        if self.config.relative:
            self._base[:] = q_s - self.signs * qh
        else:
            self._base[:] = self.offsets
        self._q_prev[:] = q_s
        self._latched = True

    def map(self, sample, slave_state, out: MappingResult) -> None:
        """Fill ``out``: clipped joint copy, its rate, and the FK of the target."""
        if not self._latched:
            self.reset(sample, slave_state)
        t0 = time.perf_counter()
        np.take(sample.q_rad, self.joint_map, out=self._q_raw)
        self._q_raw *= self.signs
        self._q_raw += self._base
        np.minimum(self._q_raw, self.q_max, out=out.q_rad)
        np.maximum(out.q_rad, self.q_min, out=out.q_rad)
        clip = float(np.abs(out.q_rad - self._q_raw).max())
        np.subtract(out.q_rad, self._q_prev, out=out.dq_rad_s)
        out.dq_rad_s *= self._inv_dt
        self._q_prev[:] = out.q_rad
        pin = self._pin
        pin.framesForwardKinematics(self.arm.model, self.arm.data, out.q_rad)
        m = self.arm.base_pose.actInv(self.arm.data.oMf[self.arm.ee_frame_id])
        out.target_pos_m[:] = m.translation
        out.target_quat_xyzw[:] = pin.Quaternion(m.rotation).coeffs()
        out.reached = clip == 0.0
        out.residual_m = 0.0
        out.residual_rad = clip
        out.solve_us = (time.perf_counter() - t0) * 1e6
