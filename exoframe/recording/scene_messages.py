"""Both robots and the contact wrench for Foxglove's 3D panel: ``foxglove.SceneUpdate`` messages and the robots'
link frames in ``/tf``, written by the writer process beside the trace's channels.

* **Robots** (``/scene/robots``): one frame-locked entity per link that has visual geometry, ``exo/<link>`` and
  ``slave/<link>``, each a ``ModelPrimitive`` (a binary glTF of the link's visuals in its own frame, made with
  trimesh from the URDF: the exo's parametric URDF with the live view's visuals, :func:`exo_view_urdf`; the
  slave's own URDF and meshes). Written at the recording's first tick and again every
  :data:`ROBOTS_REPEAT_S` of session time (a Foxglove seek backwards clears the 3D scene; the next copy
  brings the robots back). The meshes are built in a process of their own (nice 19), never by the loop or the
  writer; once built they are cached and the writer reads them from the cache.
* **Link frames** (``/tf``): every :data:`SCENE_PERIOD_S`, the joints' parent-to-child transforms from the
  recorded joint angles (exo: actuated, passive scapular and the two arm-length extensions; slave: its
  controlled joints, the rest at 0), closed form as :class:`exoframe.view.scene.UrdfPoser`. ``exo_base`` sits
  at :data:`~exoframe.view.scene.EXO_BASE_IN_VIEW_M` in ``world`` and the slave's base at the origin, as in
  the live view.
* **Wrench** (``/scene/wrench``): every :data:`SCENE_PERIOD_S`, entity ``wrench`` in ``slave_base``: an arrow
  from the end-effector along the force acting on the robot, :data:`~exoframe.view.scene.ARROW_M_PER_N` long
  per newton (at most ``ARROW_MAX_M``), coloured as the live view's; no arrow below ``ARROW_MIN_N``.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

ROBOTS = "/scene/robots"
WRENCH = "/scene/wrench"
#: how often the link frames and the wrench arrow are written, s of session time (50 Hz: smooth playback,
#: a tenth of the per-tick messages at 500 Hz)
SCENE_PERIOD_S = 0.02
#: how often the robots' meshes are written again, s of session time
ROBOTS_REPEAT_S = 10.0
#: the glTF media type of the models
GLB = "model/gltf-binary"


def _rpy_matrix(rpy) -> np.ndarray:
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def matrix_quat_xyzw(r: np.ndarray) -> tuple[float, float, float, float]:
    """A rotation matrix as an x-y-z-w unit quaternion (Shepperd's method)."""
    t = float(np.trace(r))
    if t > 0:
        s = 2.0 * math.sqrt(t + 1.0)
        return ((r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s)
    i = int(np.argmax(np.diag(r)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * math.sqrt(max(1e-300, 1.0 + r[i, i] - r[j, j] - r[k, k]))
    q = [0.0, 0.0, 0.0, 0.0]
    q[i] = 0.25 * s
    q[j] = (r[j, i] + r[i, j]) / s
    q[k] = (r[k, i] + r[i, k]) / s
    q[3] = (r[k, j] - r[j, k]) / s
    return (q[0], q[1], q[2], q[3])


def _quat_mul_xyzw(a, b) -> tuple[float, float, float, float]:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


class UrdfJoints:
    """A URDF's joints as parent-to-child transforms of their values (m or rad).

    Args:
        urdf_text: the URDF.
        prefix: the frame-name prefix (``exo`` -> ``exo/<link>``).
    """

    _MOVABLE = ("revolute", "continuous", "prismatic")

    def __init__(self, urdf_text: str, prefix: str) -> None:
        root = ET.fromstring(urdf_text)
        self.prefix = prefix
        self.joints = []  # (name, parent frame, child frame, kind, t0, q0 xyzw, axis, axis in parent, mimic)
        children = set()
        for j in root.findall("joint"):
            origin = j.find("origin")
            xyz = [float(v) for v in (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split()]
            rpy = [float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()]
            ax = j.find("axis")
            axis = np.array([float(v) for v in (ax.get("xyz") if ax is not None else "1 0 0").split()])
            axis = axis / np.linalg.norm(axis)
            rot = _rpy_matrix(rpy)
            mim = j.find("mimic")
            mimic = None if mim is None else (mim.get("joint"), float(mim.get("multiplier", 1.0)),
                                              float(mim.get("offset", 0.0)))
            parent, child = j.find("parent").get("link"), j.find("child").get("link")
            children.add(child)
            # plain float tuples: the writer evaluates every joint 50 times a second, and numpy scalars made
            # that 133 µs a call
            self.joints.append((j.get("name"), f"{prefix}/{parent}", f"{prefix}/{child}", j.get("type"),
                                tuple(float(x) for x in xyz), tuple(float(x) for x in matrix_quat_xyzw(rot)),
                                tuple(float(x) for x in axis), tuple(float(x) for x in rot @ axis), mimic))
        links = [el.get("name") for el in root.findall("link")]
        roots = [n for n in links if n not in children]
        #: the tree's root link (the robot's base frame)
        self.root = f"{prefix}/{roots[0] if roots else links[0]}"
        self.names = [j[0] for j in self.joints]

    def transforms(self, q: dict) -> list[tuple[str, str, tuple, tuple]]:
        """``(parent, child, translation xyz, rotation xyzw)`` of every joint for the values ``q`` (name ->
        value; a joint not given is at 0, a mimic joint follows its source)."""
        out = []
        for name, parent, child, kind, t0, q0, axis, axis_p, mimic in self.joints:
            v = q.get(name, 0.0)
            if mimic is not None:
                v = mimic[1] * q.get(mimic[0], 0.0) + mimic[2]
            if kind == "prismatic":
                out.append((parent, child, (t0[0] + axis_p[0] * v, t0[1] + axis_p[1] * v, t0[2] + axis_p[2] * v),
                            q0))
            elif kind in ("revolute", "continuous"):
                c, s = math.cos(0.5 * v), math.sin(0.5 * v)
                out.append((parent, child, t0, _quat_mul_xyzw(q0, (s * axis[0], s * axis[1], s * axis[2], c))))
            else:
                out.append((parent, child, t0, q0))
        return out


def link_models(urdf, prefix: str) -> dict[str, tuple[bytes, tuple]]:
    """``{frame: (glb bytes, rgba)}``: each link's visual geometry of a loaded ``yourdfpy.URDF`` (its scene
    graph: meshes, boxes, cylinders, spheres, already placed by their visual origins) as one binary glTF in
    the link's frame; ``rgba`` is the link's first colour (the model carries its own)."""
    import trimesh

    graph = urdf.scene.graph
    per_link: dict[str, list] = {}
    for node in graph.nodes_geometry:
        parent = graph.transforms.parents.get(node)
        if parent is None:
            continue
        transform, geom_name = graph.get(node, parent)
        mesh = urdf.scene.geometry[geom_name].copy()
        if getattr(mesh.visual, "kind", None) == "texture":
            mesh.visual = mesh.visual.to_color()
        mesh.apply_transform(transform)
        per_link.setdefault(parent, []).append(mesh)
    out = {}
    for link, meshes in per_link.items():
        colour = (0.7, 0.7, 0.7, 1.0)
        vis = getattr(meshes[0], "visual", None)
        if vis is not None and getattr(vis, "kind", None) in ("face", "vertex"):
            c = np.asarray(vis.main_color, dtype=float) / 255.0
            colour = tuple(float(x) for x in c)
        out[f"{prefix}/{link}"] = (trimesh.Scene(meshes).export(file_type="glb"), colour)
    return out


#: set to a directory to keep the robots' models there (default: the user's cache directory, exoframe/scene);
#: "off": never cache
CACHE_ENV = "EXOFRAME_SCENE_CACHE"


def _cache_file(slave_urdf: str | None, with_exo: bool) -> Path | None:
    """Where the models of these URDFs are cached: named by a hash of the URDF texts, the slave's mesh files
    (name, size, mtime) and the trimesh version, so an edited URDF or mesh builds anew."""
    import hashlib

    where = os.environ.get(CACHE_ENV)
    if where == "off":
        return None
    if not where:
        import platformdirs

        where = str(Path(platformdirs.user_cache_dir("exoframe")) / "scene")
    from importlib.metadata import version

    from exoframe.view.exo_visual import exo_view_urdf

    # the installed trimesh's version from its metadata (the same string as trimesh.__version__): importing
    # trimesh only to name the cache entry cost ~0.8 s of the writer's start-up on a cache hit
    h = hashlib.sha256(f"v1 trimesh {version('trimesh')} exo {with_exo}\n".encode())
    if with_exo:
        h.update(exo_view_urdf().encode())
    if slave_urdf:
        import re

        from exoframe.view.scene import mesh_path

        p = Path(slave_urdf)
        text = p.read_bytes()
        h.update(text)
        for name in sorted(set(re.findall(rb'filename="([^"]+)"', text))):  # the meshes the URDF names
            f = Path(mesh_path(name.decode(), p.parent))
            st = f.stat() if f.is_file() else None
            h.update(f"{name!r} {st.st_size if st else -1} {st.st_mtime_ns if st else -1}\n".encode())
    return Path(where) / f"{h.hexdigest()[:32]}.pickle"


def _cache_path(slave_urdf: str | None, with_exo: bool) -> Path | None:
    """:func:`_cache_file`, or None when it cannot be named (an unreadable URDF, trimesh's metadata missing)."""
    try:
        return _cache_file(slave_urdf, with_exo)
    except (OSError, ImportError):
        return None


def _read_cache(cache: Path | None) -> dict | None:
    """The models pickled at ``cache``, or None when there are none there (or the entry is damaged)."""
    import pickle

    if cache is not None and cache.is_file():
        try:
            return pickle.loads(cache.read_bytes())
        except Exception:  # a damaged cache entry: build anew
            pass
    return None


def cached_models(slave_urdf: str | None, with_exo: bool) -> dict | None:
    """Both robots' :func:`link_models` from the cache (:data:`CACHE_ENV`), or None when it does not hold them
    (or the entry is damaged): one file read and unpickle, a few ms."""
    return _read_cache(_cache_path(slave_urdf, with_exo))


def load_models(slave_urdf: str | None, with_exo: bool) -> dict:
    """Both robots' :func:`link_models` (the slow part: the slave's meshes, ~1.5 s for the Panda), from the
    cache (:data:`CACHE_ENV`) when it holds them; built and cached otherwise (a cache that cannot be written is
    skipped)."""
    import pickle

    cache = _cache_path(slave_urdf, with_exo)  # named once: hashing the URDF and its meshes' stats
    models = _read_cache(cache)
    if models is not None:
        return models
    from exoframe.view.exo_visual import exo_view_urdf
    from exoframe.view.scene import _load_urdf

    models = {}
    if with_exo:
        models.update(link_models(_load_urdf(text=exo_view_urdf()), "exo"))
    if slave_urdf:
        models.update(link_models(_load_urdf(path=Path(slave_urdf)), "slave"))
    if cache is not None:
        try:
            cache.parent.mkdir(parents=True, exist_ok=True)
            tmp = cache.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_bytes(pickle.dumps(models))
            os.replace(tmp, cache)
        except OSError:
            pass
    return models


def _lowest_priority() -> None:
    try:
        os.nice(19)
    except OSError:
        pass


def _build_models(conn, slave_urdf: str | None, with_exo: bool) -> None:
    """The model process's body: :func:`load_models` at the lowest priority, sent as ``("ok", models)`` or
    ``("err", message)`` on ``conn``."""
    _lowest_priority()
    try:
        msg = ("ok", load_models(slave_urdf, with_exo))
    except Exception as err:  # noqa: BLE001 -- reported by the writer (the robots are not drawn)
        msg = ("err", f"{type(err).__name__}: {err}")
    conn.send(msg)
    conn.close()


class RecordedScene:
    """The writer process's part of the 3-D scene (see the module): channels on ``ctx``, rows of the trace.

    Args:
        ctx: the foxglove context the recording's channels are on.
        index: the trace's column index.
        exo_joints, passive_joints: the exo's joint names (None: no master station).
        slave_joints: the slave's controlled joints (None: no slave station).
        slave_urdf: the slave's URDF file (None: the slave robot is not drawn).
    """

    def __init__(self, ctx, index: dict, exo_joints, passive_joints, slave_joints, slave_urdf=None) -> None:
        from foxglove.channels import SceneUpdateChannel

        from exoframe.exo.urdf_builder import FOREARM_EXT_JOINT, UPPER_EXT_JOINT
        from exoframe.view.exo_visual import exo_view_urdf

        self.robots = SceneUpdateChannel(ROBOTS, context=ctx)
        self.wrench = SceneUpdateChannel(WRENCH, context=ctx) if slave_joints is not None else None
        self.exo = self.slave = None
        self._exo_ix: list = []
        self._slave_ix: list = []
        if exo_joints is not None:
            self.exo = UrdfJoints(exo_view_urdf(), "exo")
            self._exo_ix = [(n, index[f"q_h_{n}"]) for n in exo_joints]
            self._exo_ix += [(n, index[f"passive_{n}"]) for n in passive_joints]
            self._exo_ix += [(UPPER_EXT_JOINT, index["arm_upper_m"]), (FOREARM_EXT_JOINT, index["arm_fore_m"])]
        if slave_joints is not None and slave_urdf and Path(slave_urdf).is_file():
            self.slave = UrdfJoints(Path(slave_urdf).read_text(), "slave")
            self._slave_ix = [(n, index[f"q_r_{n}"]) for n in slave_joints]
        self._i_ee = index.get("ee_r_x")
        self._i_f = index.get("f_x")
        self._t0_ns: int | None = None
        self._next_scene_s = -math.inf
        self._next_robots_s = -math.inf
        self.robots_written = 0
        self.error: str | None = None
        self._builder = self._conn = None
        urdf = slave_urdf if self.slave else None
        # cached (every run after the first with these URDFs): read here, a few ms; a run's close no longer
        # waits for a second process's start-up (an interpreter, numpy, trimesh: ~1 s) to draw the robots
        self._models = cached_models(urdf, self.exo is not None)
        if self._models is None:
            # built in a process of its own at the lowest priority (a thread of this one would take this
            # process's interpreter lock from the rows for seconds: the ring would fill). A plain process and
            # a pipe, not a Pool: a Pool's worker killed while idle holds its task queue's lock, and the Pool's
            # terminate() then waited on that lock for good (the writer hit its 120 s bound)
            import multiprocessing

            ctx = multiprocessing.get_context("spawn")
            self._conn, send = ctx.Pipe(duplex=False)
            self._builder = ctx.Process(target=_build_models, args=(send, urdf, self.exo is not None),
                                        daemon=True, name="scene-models")
            self._builder.start()
            send.close()
        self._load_args = (urdf, self.exo is not None)

    def _collect(self, wait: bool) -> None:
        """Take the loaded models when they are ready (``wait``, at the recording's end: now).

        At the end the run is over, so nothing is left to protect from this process's interpreter lock: when the
        lowest-priority process has not delivered them by then, it is SIGKILLed and the models are built here,
        at this thread's priority. Waiting for it instead, beside a 2-process CPU load (``make test-under-load``,
        fresh clone: the cache cold), took past the run's 120 s bound on its writer, which then killed the
        writer and left the MCAP file without its footer."""
        if self._models is not None or self._conn is None:
            return
        try:
            ready = self._conn.poll(0)
        except OSError:  # the process died and its end is closed: build here
            ready = False
        if not wait and not ready:
            return
        try:
            if ready:
                kind, value = self._conn.recv()
                if kind != "ok":
                    raise RuntimeError(value)
                self._models = value
            else:
                self._end_builder()
                self._models = load_models(*self._load_args)
        except Exception as err:  # the robots are not drawn; the recording goes on
            self.error = f"{type(err).__name__}: {err}"
            self._models = {}
        self._end_builder()

    def _end_builder(self) -> None:
        """Kill the model process if it still runs (SIGKILL: a stopped or starved one too), reap it, close the pipe."""
        proc, conn = self._builder, self._conn
        self._builder = self._conn = None
        if proc is not None:
            if proc.is_alive():
                proc.kill()
            proc.join(10.0)
        if conn is not None:
            conn.close()

    def static_transforms(self) -> list[tuple[str, str, tuple, tuple]]:
        """Each robot's base frame to its URDF's root link (the same frame)."""
        ident = (0.0, 0.0, 0.0, 1.0)
        out = []
        if self.exo is not None:
            out.append(("exo_base", self.exo.root, (0.0, 0.0, 0.0), ident))
        if self.slave is not None:
            out.append(("slave_base", self.slave.root, (0.0, 0.0, 0.0), ident))
        return out

    def due(self, t_s: float) -> bool:
        """True when row time ``t_s`` is a scene tick (every :data:`SCENE_PERIOD_S`)."""
        if t_s + 1e-9 < self._next_scene_s:
            return False
        self._next_scene_s = max(self._next_scene_s + SCENE_PERIOD_S, t_s + SCENE_PERIOD_S * 0.5) \
            if math.isfinite(self._next_scene_s) else t_s + SCENE_PERIOD_S
        return True

    def link_transforms(self, r: list) -> list[tuple[str, str, tuple, tuple]]:
        """The robots' base-to-root and joint transforms at trace row ``r``."""
        out = self.static_transforms()
        if self.exo is not None:
            out += self.exo.transforms({n: r[i] for n, i in self._exo_ix})
        if self.slave is not None:
            out += self.slave.transforms({n: r[i] for n, i in self._slave_ix})
        return out

    def write(self, r: list, t_ns: int, stamp, final: bool = False) -> None:
        """The wrench arrow at row ``r`` and, when due and loaded (or ``final``: waited for), the robots."""
        from foxglove.messages import SceneUpdate

        t_s = r[0]
        if self._t0_ns is None:
            self._t0_ns = t_ns
        if self.wrench is not None and self._i_f is not None:
            self.wrench.log(SceneUpdate(entities=[wrench_entity(r[self._i_ee: self._i_ee + 3],
                                                                r[self._i_f: self._i_f + 3], stamp)]),
                            log_time=t_ns)
        self._collect(wait=final)
        if self._models is not None and (final or t_s >= self._next_robots_s):
            first = self.robots_written == 0
            # the first copy is stamped at the recording's first tick, wherever it lands in the file
            log_t = self._t0_ns if first else t_ns
            self.robots.log(self.robots_update(stamp if not first else None, log_t), log_time=log_t)
            self.robots_written += 1
            self._next_robots_s = (t_s if not first else self._t0_ns * 1e-9) + ROBOTS_REPEAT_S

    def robots_update(self, stamp, t_ns: int):
        """The ``SceneUpdate`` of every link with geometry (``models`` loaded)."""
        from foxglove.messages import (
            Color,
            ModelPrimitive,
            Pose,
            Quaternion,
            SceneEntity,
            SceneUpdate,
            Timestamp,
            Vector3,
        )

        if stamp is None:
            stamp = Timestamp(sec=t_ns // 1_000_000_000, nsec=t_ns % 1_000_000_000)
        ents = []
        for frame, (glb, rgba) in sorted(self._models.items()):
            r, g, b, a = rgba
            ents.append(SceneEntity(timestamp=stamp, frame_id=frame, id=frame, frame_locked=True, models=[
                ModelPrimitive(pose=Pose(position=Vector3(x=0.0, y=0.0, z=0.0),
                                         orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)),
                               scale=Vector3(x=1.0, y=1.0, z=1.0), color=Color(r=r, g=g, b=b, a=a),
                               override_color=False, media_type=GLB, data=glb)]))
        return SceneUpdate(entities=ents)


def arrow_geometry(ee_m, force_n) -> tuple[tuple, tuple, float] | None:
    """The wrench arrow: ``(start xyz, orientation xyzw turning +x onto the force, length m)``, or None below
    :data:`~exoframe.view.scene.ARROW_MIN_N` (or a force not known)."""
    from exoframe.view.scene import ARROW_M_PER_N, ARROW_MAX_M, ARROW_MIN_N

    f = np.asarray(force_n, dtype=float)
    mag = float(np.linalg.norm(f))
    if not math.isfinite(mag) or mag < ARROW_MIN_N or not all(math.isfinite(x) for x in ee_m):
        return None
    d = f / mag
    # the shortest rotation of +x onto d: axis x cross d, angle acos(d_x)
    w = 1.0 + d[0]
    if w < 1e-9:  # d = -x: half a turn about z
        quat = (0.0, 0.0, 1.0, 0.0)
    else:
        q = np.array([0.0, -d[2], d[1], w])
        q /= np.linalg.norm(q)
        quat = (float(q[0]), float(q[1]), float(q[2]), float(q[3]))
    return tuple(float(x) for x in ee_m), quat, min(ARROW_MAX_M, ARROW_M_PER_N * mag)


def wrench_entity(ee_m, force_n, stamp):
    """Entity ``wrench`` in ``slave_base``: one arrow (:func:`arrow_geometry`) or none."""
    from foxglove.messages import ArrowPrimitive, Color, Pose, Quaternion, SceneEntity, Vector3

    from exoframe.view.scene import force_colour

    arrows = []
    geo = arrow_geometry(ee_m, force_n)
    if geo is not None:
        (x, y, z), (qx, qy, qz, qw), length = geo
        head = min(0.03, 0.4 * length)
        r, g, b = (c / 255.0 for c in force_colour(float(np.linalg.norm(force_n))))
        arrows.append(ArrowPrimitive(pose=Pose(position=Vector3(x=x, y=y, z=z),
                                               orientation=Quaternion(x=qx, y=qy, z=qz, w=qw)),
                                     shaft_length=length - head, shaft_diameter=0.012, head_length=head,
                                     head_diameter=0.03, color=Color(r=r, g=g, b=b, a=1.0)))
    return SceneEntity(timestamp=stamp, frame_id="slave_base", id="wrench", frame_locked=False, arrows=arrows)
