"""The 3-D scene: the exoskeleton from its live URDF, the slave robot from its URDF, the target frame, the
contact wrench as an arrow and the scene's obstacles, drawn with viser.

Scene tree (node names a test or a person can look for): ``/exo`` (the exo's links under
``/exo/visual/base_link/...``), ``/slave`` (the slave's links), ``/target``, ``/wrench``, ``/obstacles/<i>``.
The slave stands at the world origin (its base frame); the exo's base (the operator's shoulder centre) at
:data:`EXO_BASE_IN_VIEW_M` beside it, both facing +x.
"""

from __future__ import annotations

import math
from functools import partial
from pathlib import Path

import numpy as np

from exoframe.view.exo_visual import EXTENSION_JOINTS, exo_view_urdf
from exoframe.view.frame import ViewFrame

#: where the exo's base frame (the operator's shoulder centre) stands in the view's world, m
EXO_BASE_IN_VIEW_M = (0.0, -0.8, 0.45)
#: wrench arrow length per newton, m/N, and its longest length, m
ARROW_M_PER_N = 0.01
ARROW_MAX_M = 0.4
#: the force at which the arrow is fully red, N (green at 0 N)
ARROW_RED_N = 30.0
#: the smallest force drawn, N (below it the arrow is hidden)
ARROW_MIN_N = 0.2
OBSTACLE_RGB = (150, 110, 80)
#: the initial camera: in front of both robots, looking between them, m
CAMERA_POSITION_M = (1.5, -0.45, 0.95)
CAMERA_LOOK_AT_M = (0.1, -0.45, 0.35)


def force_colour(force_n: float) -> tuple[int, int, int]:
    """RGB of the wrench arrow: green at 0 N through yellow to red at :data:`ARROW_RED_N` and above."""
    x = min(max(force_n / ARROW_RED_N, 0.0), 1.0)
    return (int(round(255 * min(1.0, 2 * x))), int(round(255 * min(1.0, 2 * (1 - x)))), 40)


def _load_urdf(path: Path | None = None, text: str | None = None):
    import yourdfpy

    if text is not None:
        import io

        return yourdfpy.URDF.load(io.StringIO(text), build_collision_scene_graph=False, load_collision_meshes=False)
    urdf = yourdfpy.URDF.load(str(path), build_collision_scene_graph=False, load_collision_meshes=False,
                              filename_handler=partial(mesh_path, urdf_dir=path.parent))
    for mesh in urdf.scene.geometry.values():
        # a textured mesh (pybullet_data's Panda samples a palette image) as per-vertex colours: the browser
        # gets no image per mesh, which would be re-encoded for every one of them (seconds at start-up)
        if getattr(mesh.visual, "kind", None) == "texture":
            mesh.visual = mesh.visual.to_color()
    return urdf


def mesh_path(fname: str, urdf_dir: Path) -> str:
    """A mesh file name of a URDF as pybullet resolves it: ``package://`` (or any ``scheme://``) dropped and
    the rest taken relative to the URDF's directory (``pybullet_data``'s robots name their meshes so)."""
    rel = fname.split("://", 1)[1] if "://" in fname else fname
    p = Path(rel)
    return str(p if p.is_absolute() else urdf_dir / p)


def _wxyz(quat_xyzw: np.ndarray) -> tuple[float, float, float, float]:
    return (float(quat_xyzw[3]), float(quat_xyzw[0]), float(quat_xyzw[1]), float(quat_xyzw[2]))


def _rpy_wxyz(rpy) -> tuple[float, float, float, float]:
    """URDF roll-pitch-yaw (R = Rz(y) Ry(p) Rx(r)) as a w-x-y-z quaternion."""
    r, p, y = (0.5 * float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy)


def _quat_mul(a, b) -> tuple[float, float, float, float]:
    """Hamilton product of two w-x-y-z quaternions."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def _matrix_wxyz(r: np.ndarray) -> tuple[float, float, float, float]:
    """A rotation matrix as a w-x-y-z quaternion."""
    from viser import transforms

    w, x, y, z = (float(v) for v in transforms.SO3.from_matrix(r).wxyz)
    return (w, x, y, z)


class UrdfPoser:
    """Poses a ``viser.extras.ViserUrdf``'s joint frames from a configuration, cheaply.

    Each joint frame holds its joint's parent-to-child transform, which only a movable joint's own value
    changes: the origin turned by ``q`` about the axis (revolute) or slid ``q`` along it (prismatic), a
    closed form. The first :meth:`update` goes through ``ViserUrdf.update_cfg`` (yourdfpy's forward
    kinematics, every frame, the fixed joints too); later ones set only the movable joints' frames whose
    value changed, without forward kinematics. ``tests/unit/test_view_scene.py`` checks the frames against
    ``update_cfg``'s.
    """

    _MOVABLE = ("revolute", "continuous", "prismatic")

    def __init__(self, viser_urdf) -> None:
        self.urdf = viser_urdf
        names = list(viser_urdf.get_actuated_joint_names())
        joints = getattr(viser_urdf, "_joint_map_values", None)
        frames = getattr(viser_urdf, "_joint_frames", None)
        self.joints: list | None = None  # None: this viser's ViserUrdf is not the one known; update_cfg only
        if joints is not None and frames is not None and len(joints) == len(frames):
            scale = float(getattr(viser_urdf, "_scale", 1.0))
            self.joints = []
            for joint, frame in zip(joints, frames):
                if joint.type not in self._MOVABLE:
                    continue
                src, mult, off = joint.name, 1.0, 0.0
                if joint.mimic is not None:
                    src = joint.mimic.joint
                    mult = 1.0 if joint.mimic.multiplier is None else float(joint.mimic.multiplier)
                    off = 0.0 if joint.mimic.offset is None else float(joint.mimic.offset)
                origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)
                axis = np.asarray(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), dtype=float)
                axis = axis / np.linalg.norm(axis)
                self.joints.append((frame, joint.type == "prismatic", names.index(src), mult, off,
                                    _matrix_wxyz(origin[:3, :3]), origin[:3, 3] * scale,
                                    origin[:3, :3] @ axis * scale, tuple(float(a) for a in axis)))
            self._last = np.full(len(self.joints), np.nan)
        self._first = True

    def update(self, cfg: np.ndarray) -> None:
        """Pose the frames for the actuated-joint configuration ``cfg`` (``get_actuated_joint_names`` order)."""
        if self.joints is None or self._first:
            self.urdf.update_cfg(cfg)
            self._first = False
            if self.joints is not None:
                for k, (_, _, idx, mult, off, *_rest) in enumerate(self.joints):
                    self._last[k] = mult * cfg[idx] + off
            return
        last = self._last
        for k, (frame, prismatic, idx, mult, off, q0, t0, axis_parent, axis) in enumerate(self.joints):
            q = mult * float(cfg[idx]) + off
            if q == last[k]:
                continue
            last[k] = q
            if prismatic:
                frame.position = t0 + axis_parent * q
            else:
                c, s = math.cos(0.5 * q), math.sin(0.5 * q)
                frame.wxyz = _quat_mul(q0, (c, s * axis[0], s * axis[1], s * axis[2]))


class TeleopScene:
    """The robots, target, wrench and obstacles on a viser server; :meth:`show` poses them from a frame.

    Args:
        server: the ``viser.ViserServer``.
        slave_urdf: the slave robot's URDF file (its meshes resolved relative to it, e.g. ``pybullet_data``).
        slave_joint_names: the slave's controlled joints, in :attr:`ViewFrame.q_r_rad` order.
        obstacles: ``(centre_m, half_extents_m, rpy_rad)`` boxes in the slave base frame.
    """

    def __init__(self, server, slave_urdf: str | Path, slave_joint_names, obstacles=()) -> None:
        from viser.extras import ViserUrdf

        self.server = server
        scene = server.scene
        scene.set_up_direction("+z")
        # no environment map (viser fetches its images from the web; this page must work offline) and no
        # shadows: a software-rendered browser (no GPU) keeps up
        scene.configure_environment_map(None)
        scene.configure_default_lights(enabled=True, cast_shadow=False)
        server.initial_camera.position = CAMERA_POSITION_M
        server.initial_camera.look_at = CAMERA_LOOK_AT_M
        scene.add_grid("/ground", width=3.0, height=3.0, cell_size=0.1, position=(0.0, -0.4, 0.0))
        # the exo: its own parametric URDF, extension joints posed with the live arm lengths
        scene.add_frame("/exo", show_axes=False, position=EXO_BASE_IN_VIEW_M)
        self.exo = ViserUrdf(server, _load_urdf(text=exo_view_urdf()), root_node_name="/exo")
        names = self.exo.get_actuated_joint_names()
        from exoframe.exo.geometry import JOINT_NAMES

        self._exo_poser = UrdfPoser(self.exo)
        self._exo_cfg = np.zeros(len(names))
        self._exo_q_idx = np.array([names.index(n) for n in JOINT_NAMES])
        self._exo_ext_idx = np.array([names.index(n) for n in EXTENSION_JOINTS])
        # the slave: its own URDF and meshes; joints it does not control (fingers) stay at 0
        scene.add_frame("/slave", show_axes=False)
        self.slave = ViserUrdf(server, _load_urdf(path=Path(slave_urdf)), root_node_name="/slave")
        snames = self.slave.get_actuated_joint_names()
        missing = [n for n in slave_joint_names if n not in snames]
        if missing:
            raise ValueError(f"view: slave joints {missing} are not in {slave_urdf} (its joints: {snames})")
        self._slave_poser = UrdfPoser(self.slave)
        self._slave_cfg = np.zeros(len(snames))
        self._slave_q_idx = np.array([snames.index(n) for n in slave_joint_names])
        self.target = scene.add_frame("/target", axes_length=0.08, axes_radius=0.004)
        self.wrench = scene.add_arrows("/wrench", points=np.zeros((1, 2, 3), dtype=np.float32),
                                       colors=force_colour(0.0), shaft_radius=0.006, head_radius=0.015,
                                       head_length=0.03, visible=False)
        for i, (centre, half, rpy) in enumerate(obstacles):
            scene.add_box(f"/obstacles/{i}", color=OBSTACLE_RGB, dimensions=tuple(2.0 * float(h) for h in half),
                          position=tuple(float(c) for c in centre), wxyz=_rpy_wxyz(rpy), opacity=0.35)
        self._last_exo = np.full(self._exo_cfg.shape, np.nan)
        self._last_slave = np.full(self._slave_cfg.shape, np.nan)
        self._arrow = np.zeros((1, 2, 3), dtype=np.float32)

    def show(self, f: ViewFrame) -> None:
        """Pose the robots, the target and the wrench arrow from ``f`` (only what changed is sent)."""
        cfg = self._exo_cfg
        cfg[self._exo_q_idx] = f.q_h_rad
        if np.all(np.isfinite(f.arm_lengths_mm)):
            cfg[self._exo_ext_idx] = f.arm_lengths_mm * 1e-3  # the extension joints' unit: m
        if not np.array_equal(cfg, self._last_exo) and np.all(np.isfinite(cfg)):
            self._exo_poser.update(cfg)
            self._last_exo[:] = cfg
        scfg = self._slave_cfg
        scfg[self._slave_q_idx] = f.q_r_rad
        if not np.array_equal(scfg, self._last_slave) and np.all(np.isfinite(scfg)):
            self._slave_poser.update(scfg)
            self._last_slave[:] = scfg
        if np.all(np.isfinite(f.target_pos_m)) and np.all(np.isfinite(f.target_quat_xyzw)):
            self.target.position = tuple(float(x) for x in f.target_pos_m)
            self.target.wxyz = _wxyz(f.target_quat_xyzw)
        force = f.force_n
        if force >= ARROW_MIN_N:
            length = min(ARROW_MAX_M, ARROW_M_PER_N * force)
            self._arrow[0, 0] = f.ee_r_pos_m
            self._arrow[0, 1] = f.ee_r_pos_m + f.wrench_n[:3] * (length / force)
            self.wrench.points = self._arrow.copy()
            self.wrench.colors = np.array([force_colour(force)], dtype=np.uint8)
            self.wrench.visible = True
        elif self.wrench.visible:
            self.wrench.visible = False
