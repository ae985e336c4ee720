"""The exoskeleton as the view draws it: the exo model's own parametric URDF plus visual geometry.

The URDF is :func:`exoframe.exo.urdf_builder.build_urdf` (the one the exo model is built from), with the two
prismatic extension joints kept: the view poses them with the operator's live arm lengths, so the upper arm
and the forearm telescope exactly as the model's J3-J4 / J4-J5 spacings do (the paper's live model update).
Each arm segment is drawn as the exo's sliding rail: an outer tube on the proximal link and a thinner inner
tube on the slider, whose frame is the next joint; the longer the arm, the more of the inner tube shows.

Only ``<visual>`` elements are added (and materials); the kinematic chain, its joints and their limits are the
builder's, untouched, which :func:`exo_view_urdf` leaves to a test to check against the model.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from exoframe.exo.urdf_builder import FOREARM_EXT_JOINT, UPPER_EXT_JOINT, build_urdf

#: materials, RGBA 0..1
MATERIALS = {"exo_frame": (0.20, 0.45, 0.85, 1.0), "exo_motor": (0.15, 0.15, 0.18, 1.0),
             "exo_rail": (0.80, 0.82, 0.86, 1.0), "exo_handle": (0.95, 0.55, 0.10, 1.0)}
_HALF_PI = math.pi / 2

# (link, geometry, size, origin xyz, origin rpy, material); cylinders lie along their frame's z.
# The actuated joints' axes are their child link's z: a motor is a short cylinder on it.
_VISUALS = (
    ("base_link", "box", (0.06, 0.10, 0.14), (0.0, 0.10, 0.0), (0.0, 0.0, 0.0), "exo_frame"),
    ("shoulder_base", "cylinder", (0.030, 0.05), (0.0, 0.0, 0.02), (0.0, 0.0, 0.0), "exo_frame"),
    ("link_1", "cylinder", (0.040, 0.055), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), "exo_motor"),
    ("link_2", "cylinder", (0.040, 0.055), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), "exo_motor"),
    ("link_3", "cylinder", (0.045, 0.03), (0.0, 0.0, 0.03), (0.0, 0.0, 0.0), "exo_motor"),
    # upper arm: outer tube 40..260 mm from the shoulder; inner tube 30..220 mm before the elbow
    ("link_3", "cylinder", (0.018, 0.22), (0.0, 0.0, 0.15), (0.0, 0.0, 0.0), "exo_frame"),
    ("upper_arm_slider", "cylinder", (0.012, 0.19), (0.0, 0.0, -0.125), (0.0, 0.0, 0.0), "exo_rail"),
    ("link_4", "cylinder", (0.032, 0.05), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), "exo_motor"),
    ("link_5", "cylinder", (0.035, 0.025), (0.0, 0.0, 0.025), (0.0, 0.0, 0.0), "exo_motor"),
    # forearm: outer tube 30..200 mm from the elbow; inner tube 30..180 mm before the wrist
    ("link_5", "cylinder", (0.015, 0.17), (0.0, 0.0, 0.115), (0.0, 0.0, 0.0), "exo_frame"),
    ("forearm_slider", "cylinder", (0.010, 0.15), (0.0, 0.0, -0.105), (0.0, 0.0, 0.0), "exo_rail"),
    ("link_6", "cylinder", (0.026, 0.04), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), "exo_motor"),
    ("link_7", "cylinder", (0.026, 0.04), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), "exo_motor"),
    ("link_7", "cylinder", (0.012, 0.07), (0.035, 0.0, 0.0), (0.0, _HALF_PI, 0.0), "exo_handle"),
    ("handle", "sphere", (0.02,), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), "exo_handle"),
)

#: the two joints the view sets from the live arm lengths (m: the extension joints' unit)
EXTENSION_JOINTS = (UPPER_EXT_JOINT, FOREARM_EXT_JOINT)


def _vec(v) -> str:
    return " ".join(repr(float(x)) for x in v)


def exo_view_urdf() -> str:
    """The exo model's parametric URDF text with visual geometry added to its links."""
    root = ET.fromstring(build_urdf())
    links = {el.get("name"): el for el in root.findall("link")}
    for name, rgba in MATERIALS.items():
        mat = ET.Element("material", name=name)
        ET.SubElement(mat, "color", rgba=_vec(rgba))
        root.insert(0, mat)
    for link, kind, size, xyz, rpy, material in _VISUALS:
        if link not in links:
            raise RuntimeError(f"exo view: link {link!r} is not in the exo URDF (links: {sorted(links)})")
        vis = ET.SubElement(links[link], "visual")
        ET.SubElement(vis, "origin", xyz=_vec(xyz), rpy=_vec(rpy))
        geom = ET.SubElement(vis, "geometry")
        if kind == "box":
            ET.SubElement(geom, "box", size=_vec(size))
        elif kind == "cylinder":
            ET.SubElement(geom, "cylinder", radius=repr(size[0]), length=repr(size[1]))
        else:
            ET.SubElement(geom, "sphere", radius=repr(size[0]))
        ET.SubElement(vis, "material", name=material)
    return ET.tostring(root, encoding="unicode")
