"""Scaled-pose mapping (eq. 5) solved as one quadratic program per tick with placo's KinematicsSolver.

The target pose is the eq. (5) one of the public base :class:`exoframe.kinds.pose_mapping.PoseMapping` (the
same as the built-in scaled-pose mapping's); the IK differs:
each tick solves one QP with the end-effector frame task, a low-weight posture task (regularisation
towards the pose at engage), and the joint position and velocity limits as hard constraints (the
velocity limit bounds the per-tick step by dq_max * dt). placo's robot state carries the previous
solution, so the solve is warm-started.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from exoframe.kinds.mapping import MappingContext, MappingResult
from exoframe.kinds.pose_mapping import (
    SOLUTION_NONFINITE,
    SOLUTION_REACHED,
    PoseMapping,
    PoseMappingConfig,
    pose_residual,
)
from exoframe.kinematics.arm_model import locked_joints_of


class PlacoConfig(PoseMappingConfig):
    """placo QP IK settings (the target is the scaled-pose mapping's)."""

    position_weight: float = Field(default=1.0, gt=0.0, description="frame task position weight")
    orientation_weight: float = Field(default=1.0, gt=0.0, description="frame task orientation weight")
    posture_weight: float = Field(default=1e-5, ge=0.0, description="posture regularisation weight "
                                  "(towards the joints at engage); 0 disables it")
    velocity_limits: bool = Field(default=True, description="joint velocity limits as hard constraints")
    tol_m: float = Field(default=1e-4, gt=0.0, description="position tolerance for 'reached', m")
    tol_rad: float = Field(default=1e-3, gt=0.0, description="orientation tolerance for 'reached', rad")


class PlacoIKMapping(PoseMapping):
    """Eq. (5) target + one placo QP per tick (frame task, posture task, joint and velocity limits)."""

    Config = PlacoConfig

    def __init__(self, config: PlacoConfig, context: MappingContext) -> None:
        super().__init__(config, context)
        self._make_solver(config)

    def _make_solver(self, config: PlacoConfig) -> None:
        import placo

        slave = self.context.slave
        robot = placo.RobotWrapper(str(slave.urdf_path), placo.Flags.ignore_collisions)
        all_joints = list(robot.joint_names())
        names = list(self.arm.joint_names)
        missing = [j for j in names if j not in all_joints]
        if missing:
            raise ValueError(f"placo-ik: joints {missing} not in {slave.urdf_path}; it has {all_joints}")
        solver = placo.KinematicsSolver(robot)
        solver.mask_fbase(True)  # the slave's base is fixed
        locked = locked_joints_of(slave)
        for j in all_joints:
            if j not in names:
                robot.set_joint(j, float(locked.get(j, 0.0)))
                solver.mask_dof(j)
        for j, lo, hi, v in zip(names, self.arm.q_min_rad, self.arm.q_max_rad, slave.dq_max_rad_s):
            robot.set_joint_limits(j, float(lo), float(hi))
            robot.set_velocity_limit(j, float(v))
        solver.enable_joint_limits(True)
        solver.enable_velocity_limits(config.velocity_limits)
        solver.dt = float(self.context.dt_s)
        robot.update_kinematics()
        base = getattr(slave, "base_frame", "")
        self._T_world_base = robot.get_T_world_frame(base) if base else np.eye(4)
        self._base_identity = bool(np.allclose(self._T_world_base, np.eye(4)))
        self._frame_task = solver.add_frame_task(slave.ee_frame, robot.get_T_world_frame(slave.ee_frame))
        self._frame_task.configure("ee", "soft", config.position_weight, config.orientation_weight)
        self._posture = None
        if config.posture_weight > 0:
            self._posture = solver.add_joints_task()
            self._posture.configure("posture", "soft", config.posture_weight)
        self._robot, self._solver = robot, solver
        self._names = names
        self._q_idx = np.array([robot.get_joint_offset(j) for j in names], dtype=np.intp)
        self._ee = slave.ee_frame
        self._T = np.eye(4)  # the eq. (5) target as the 4x4 pose placo takes
        self._T_p = self._T[:3, 3]
        self.target_rot = self._T[:3, :3]  # the base writes R* straight into it
        self._res = np.zeros(2)
        self._tol = np.array([config.tol_m, config.tol_rad])

    def reset(self, sample, slave_state) -> None:
        """Latch the eq. (5) reference and put placo's state (and the posture target) at the slave's joints."""
        super().reset(sample, slave_state)
        robot = self._robot
        for j, q in zip(self._names, self.q_prev_rad):
            robot.set_joint(j, float(q))
        robot.update_kinematics()
        if self._posture is not None:
            self._posture.set_joints({j: float(q) for j, q in zip(self._names, self.q_prev_rad)})

    def solve(self, target_pos_m, target_rot, out: MappingResult) -> None:
        """One QP solve towards the eq. (5) target; fills ``out`` in place."""
        T = self._T  # its rotation is already the target's (target_rot is a view of it)
        self._T_p[:] = target_pos_m
        if not self._base_identity:
            T = self._T_world_base @ T
        robot = self._robot
        self._frame_task.T_world_frame = T
        self._solver.solve(True)  # returns the step; True applies it to robot.state.q
        robot.update_kinematics()
        # (state.q is a view of placo's current buffer, which a solve may reallocate: read it every tick);
        # the residual is placo's own FK of the new state against the target
        res = self._res
        code = self.accept_solution(robot.state.q, self._q_idx, robot.get_T_world_frame(self._ee), T, self._tol,
                                    res, out)
        if code == SOLUTION_NONFINITE:
            # a failed QP must never reach the slave: stay at the previous target
            for j, q in zip(self._names, self.q_prev_rad):
                robot.set_joint(j, float(q))
            robot.update_kinematics()
            out.q_rad[:] = self.q_prev_rad
            out.dq_rad_s.fill(0.0)
            pose_residual(robot.get_T_world_frame(self._ee), T, res)  # where it stays, against the target
            out.reached = False
        else:
            out.reached = code == SOLUTION_REACHED
        out.residual_m = float(res[0])
        out.residual_rad = float(res[1])
