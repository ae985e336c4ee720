"""What one picture of the view shows: a copy of the stations' latest records, taken off the tick.

A :class:`ViewFrame` is filled by a source (the live feed's :class:`~exoframe.view.feed.FeedReader`,
or a recording) and drawn by :class:`~exoframe.view.scene.TeleopScene` and
:class:`~exoframe.view.panels.StatusPanels`. Its arrays are preallocated once; a source copies into them.
"""

from __future__ import annotations

import math

import numpy as np


class ViewFrame:
    """The latest state of a teleoperation run, as the view draws it.

    Attributes:
        t_s: session time, s.
        q_h_rad (7,): the exoskeleton's measured joint angles, rad.
        arm_lengths_mm (2,): the exo model's upper-arm and forearm lengths (J3-J4, J4-J5 spacing), mm.
        q_r_rad (n,): the slave robot's measured joint angles, rad (order: the slave's ``joint_names``).
        target_pos_m (3,), target_quat_xyzw (4,): the scaled target pose in the slave base frame.
        ee_r_pos_m (3,): the slave end-effector position in its base frame, m.
        wrench_n (6,): the slave's external end-effector wrench in its base frame, [N, N m] (NaN: none).
        alpha: the force-blending weight of eq. (14)-(15) (0..1).
        passivity_w_j (2,): the passivity layer's observed port energies [master, slave] after its controllers,
            J (exoframe.control.passivity; NaN: unknown).
        engaged: the clutch is pressed (teleoperation on); holding: the slave holds its position.
        fault_lines: the latched faults, one short line each; estop_active, estop_source: the e-stop.
        tick_compute_us: the latest ticks' median compute time, µs (NaN: unknown); deadline_misses, ticks.
    """

    def __init__(self, n_slave_joints: int) -> None:
        self.t_s = 0.0
        self.q_h_rad = np.zeros(7)
        self.arm_lengths_mm = np.full(2, math.nan)
        self.q_r_rad = np.zeros(int(n_slave_joints))
        self.target_pos_m = np.zeros(3)
        self.target_quat_xyzw = np.array([0.0, 0.0, 0.0, 1.0])
        self.ee_r_pos_m = np.zeros(3)
        self.wrench_n = np.full(6, math.nan)
        self.alpha = 0.0
        self.passivity_w_j = np.full(2, math.nan)
        self.engaged = False
        self.holding = True
        self.fault_lines: tuple[str, ...] = ()
        self.estop_active = False
        self.estop_source = ""
        self.tick_compute_us = math.nan
        self.deadline_misses = 0
        self.ticks = 0

    @property
    def force_n(self) -> float:
        """|F_ext|, the magnitude of the wrench's force part, N (0 when the slave reports none)."""
        f = self.wrench_n[:3]
        return float(np.sqrt(f @ f)) if np.all(np.isfinite(f)) else 0.0

    @property
    def tracking_error_m(self) -> float:
        """Distance from the slave end-effector to the scaled target, m."""
        d = self.ee_r_pos_m - self.target_pos_m
        return float(np.sqrt(d @ d))
