"""A pinocchio model of a slave arm's chain, reduced to the joints the slave controls."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def locked_joints_of(slave) -> dict[str, float]:
    """Positions of the slave's non-controlled movable URDF joints (e.g. fingers), by name.

    Read from ``slave.locked_joints`` (a dict) when the slave has it, else from ``slave.spec.locked``.
    """
    locked = getattr(slave, "locked_joints", None)
    if locked is None:
        locked = getattr(getattr(slave, "spec", None), "locked", ()) or ()
    return dict(locked)


@dataclass
class ArmModel:
    """A reduced pinocchio model whose configuration is exactly the slave's joint vector.

    Build with :meth:`from_urdf` or :meth:`from_slave`. Attributes: ``model``/``data`` (pinocchio),
    ``ee_frame_id``, ``joint_names`` (n), ``q_min_rad``/``q_max_rad`` (n,), ``base_pose`` (pinocchio SE3:
    the base frame in the model's world, fixed), ``urdf_path``.
    """

    model: object
    data: object
    ee_frame_id: int
    joint_names: list[str]
    q_min_rad: np.ndarray
    q_max_rad: np.ndarray
    base_pose: object
    urdf_path: str
    ee_frame: str

    @property
    def ee_on_serial_chain(self) -> bool:
        """True when the joints form one serial chain of 1-DoF joints and the end-effector hangs off the
        last one: then every column of pinocchio's ``data.J`` supports the end-effector (what the compiled
        IK and filter kinematics rely on)."""
        m = self.model
        return (all(m.parents[i] == i - 1 for i in range(1, m.njoints)) and m.nq == m.nv == self.n_dof
                and m.frames[self.ee_frame_id].parentJoint == m.njoints - 1)

    @property
    def n_dof(self) -> int:
        """Number of joints in the configuration vector."""
        return len(self.joint_names)

    @classmethod
    def from_urdf(cls, urdf_path: str, joint_names: list[str], ee_frame: str, base_frame: str = "",
                  q_min_rad=None, q_max_rad=None, locked_q: dict[str, float] | None = None) -> "ArmModel":
        """Load ``urdf_path`` and lock every movable joint not in ``joint_names`` (at ``locked_q`` or 0).

        Limits default to the URDF's and are intersected with ``q_min_rad``/``q_max_rad`` when given.
        Raises ``ValueError`` naming a missing joint or frame and listing what the URDF has.
        """
        import pinocchio as pin

        full = pin.buildModelFromUrdf(str(urdf_path))
        names = list(full.names)[1:]
        missing = [j for j in joint_names if j not in names]
        if missing:
            raise ValueError(f"{urdf_path}: joints {missing} not found; the URDF has {names}")
        q_ref = pin.neutral(full)
        locked_q = locked_q or {}
        lock_ids = []
        for jid, name in enumerate(full.names):
            if jid == 0 or name in joint_names:
                continue
            lock_ids.append(jid)
            if name in locked_q:
                q_ref[full.joints[jid].idx_q] = locked_q[name]
        model = pin.buildReducedModel(full, lock_ids, q_ref) if lock_ids else full
        order = list(model.names)[1:]
        if order != list(joint_names):
            raise ValueError(f"{urdf_path}: joint order {order} in the URDF differs from the slave's {joint_names}")
        if model.nq != model.nv:
            raise ValueError(f"{urdf_path}: continuous/multi-DOF joints (nq={model.nq}, nv={model.nv}) "
                             "are not supported; use revolute/prismatic joints with limits")
        for frame in (ee_frame, base_frame):
            if frame and not model.existFrame(frame):
                raise ValueError(f"{urdf_path}: frame {frame!r} not found; frames: "
                                 f"{sorted({f.name for f in model.frames})}")
        data = model.createData()
        base = pin.SE3.Identity()
        if base_frame:
            fb = model.frames[model.getFrameId(base_frame)]
            if fb.parentJoint != 0:
                raise ValueError(f"{urdf_path}: base frame {base_frame!r} moves with joint "
                                 f"{model.names[fb.parentJoint]}; it must be fixed to the world")
            base = fb.placement.copy()
        lo = np.array(model.lowerPositionLimit, dtype=float)
        hi = np.array(model.upperPositionLimit, dtype=float)
        if q_min_rad is not None:
            lo = np.maximum(lo, np.asarray(q_min_rad, dtype=float))
        if q_max_rad is not None:
            hi = np.minimum(hi, np.asarray(q_max_rad, dtype=float))
        arm = cls(model, data, model.getFrameId(ee_frame), list(joint_names), lo, hi, base, str(urdf_path),
                  ee_frame)
        # warm-up: pinocchio's first SE3 action and oMf lookup cost ~0.6 ms (its bindings resolve the overloads
        # once); without this the slave's first latch pays it inside a paced loop's first tick and misses it
        arm.fk(pin.neutral(model))
        return arm

    @classmethod
    def from_slave(cls, slave) -> "ArmModel":
        """The model of a started or constructed :class:`~exoframe.kinds.slave.SlaveRobot`'s chain."""
        locked = locked_joints_of(slave)
        return cls.from_urdf(slave.urdf_path, list(slave.joint_names), slave.ee_frame,
                             getattr(slave, "base_frame", ""), slave.q_min_rad, slave.q_max_rad, locked)

    def fk(self, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """End-effector (position (3,) m, rotation (3, 3)) in the base frame at ``q_rad`` (allocates; not hot)."""
        import pinocchio as pin

        pin.framesForwardKinematics(self.model, self.data, np.asarray(q_rad, dtype=float))
        m = self.base_pose.actInv(self.data.oMf[self.ee_frame_id])
        return m.translation.copy(), m.rotation.copy()
