"""A headless client's copy of an arm's URDF: the same robot without its ``<visual>`` elements.

Why: in DIRECT mode pybullet still parses every visual mesh a URDF names (for its software renderer). The
Panda's visual meshes are 9 MB of OBJ text against 0.4 MB of collision meshes: its first ``loadURDF`` in a
process took 0.26 s, 0.02 s without them, of every run's set-up. Nothing headless reads them: the physics
(links, joints, inertias, collision shapes, contact parameters) comes from the rest of the file, which is kept
as it is, and exoframe never asks a headless client for a camera image or visual shape data. The GUI keeps the
original file.

:func:`load_physics_urdf` writes the copy to a temporary file (its mesh file names made absolute, resolved as
pybullet resolves them: ``package://`` dropped, relative to the URDF's directory), loads it and removes it.
Where a URDF cannot be copied so (it does not parse, a mesh it names is not found that way, or it has no visual
elements at all), the original is loaded.
"""

from __future__ import annotations

import os
import tempfile


def _mesh_file(fname: str, urdf_dir: str) -> str:
    rel = fname.split("://", 1)[1] if "://" in fname else fname
    return rel if os.path.isabs(rel) else os.path.join(urdf_dir, rel)


def collision_only_text(path: str) -> str | None:
    """The URDF at ``path`` without its ``<visual>`` elements, its mesh file names absolute; None when it cannot
    be copied so (then load the original)."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError):
        return None
    removed = 0
    for link in root.iter("link"):
        for vis in link.findall("visual"):
            link.remove(vis)
            removed += 1
    if not removed:
        return None
    urdf_dir = os.path.dirname(os.path.abspath(path))
    for mesh in root.iter("mesh"):
        fname = mesh.get("filename")
        if fname is None:
            continue
        full = _mesh_file(fname, urdf_dir)
        if not os.path.isfile(full):
            return None
        mesh.set("filename", full)
    return ET.tostring(root, encoding="unicode")


def load_physics_urdf(p, path: str, client: int, **kwargs) -> int:
    """``p.loadURDF(path, **kwargs)`` in ``client`` from the collision-only copy of ``path`` (the original where
    there is none: :func:`collision_only_text`); the body id."""
    text = collision_only_text(path)
    if text is None:
        return p.loadURDF(path, physicsClientId=client, **kwargs)
    fd, tmp = tempfile.mkstemp(prefix="exoframe-physics-", suffix=".urdf")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        return p.loadURDF(tmp, physicsClientId=client, **kwargs)
    finally:
        os.unlink(tmp)
