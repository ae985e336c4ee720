"""Rigid obstacles placed around a simulated slave, validated from the profile's ``[scene]`` table.

Engine-agnostic: a simulated slave (pybullet, MuJoCo, a lab's own) reads the same presets and obstacle
tables through :func:`parse_scene` and builds each obstacle as the box :func:`box_geometry` gives. The
contact fields say what the surface is like; each engine states how it realises them.

Example profile table (positions in the robot base frame, m)::

    [scene]
    obstacles = [
      { kind = "wall", axis = "x", surface_m = 0.55 },        # a wall facing the robot at x = 0.55 m
      { kind = "table", top_m = 0.05, center_xy_m = [0.5, 0.0] },
      { kind = "box", center_m = [0.5, 0.3, 0.2], half_extents_m = [0.05, 0.05, 0.05] },
    ]
"""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from exoframe.exceptions import ConfigError

Vec2 = Annotated[list[float], Field(min_length=2, max_length=2)]
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]


class _Strict(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class _Surface(_Strict):
    """Contact properties every obstacle has.

    A compliant surface (``contact_stiffness_n_m`` K) presses back with a normal force of the penetration x (m)
    and its rate (m/s), never pulling (clamped at 0):

        F = K x + (B + alpha K x) dx/dt

    - Kelvin-Voigt, ``contact_damping_n_s_m`` B alone: the damper jumps to ``B v`` at the touch and lets go while
      the surface is still pressed (``dx/dt < -K x / B``);
    - Hunt-Crossley (Hunt and Crossley 1975, J. Appl. Mech. 42(2):440-445; exponent 1, as in Marhefka and Orin
      1999, IEEE Trans. SMC-A 29(6):566-572), ``contact_dissipation_s_m`` alpha (s/m): a damping proportional to
      the penetration, so no jump at the touch and no release while pressed unless the body leaves faster than
      ``1 / alpha``. A body meeting it at ``v_in`` comes back at a restitution that falls with ``alpha v_in``,
      towards ``1 / (alpha v_in)`` once that is above about 3. A B stated with it adds a linear damper.

    Each engine states which terms it realises (pybullet: K and B; MuJoCo: all three).
    """

    lateral_friction: float = Field(default=0.5, ge=0.0, description="Coulomb friction coefficient")
    contact_stiffness_n_m: float | None = Field(default=None, gt=0.0, le=1e8,
                                                description="surface stiffness, N/m (None: the engine's rigid contact)")
    contact_damping_n_s_m: float | None = Field(default=None, ge=0.0, le=1e6,
                                                description="surface damping, N s/m (with contact_stiffness_n_m): "
                                                "the Kelvin-Voigt law")
    contact_dissipation_s_m: float | None = Field(
        default=None, gt=0.0, le=1e5, description="Hunt-Crossley damping factor alpha, s/m (with "
        "contact_stiffness_n_m): F = K x + (B + alpha K x) dx/dt")

    @model_validator(mode="after")
    def _law_has_a_stiffness(self):
        if self.contact_dissipation_s_m is not None:
            if self.contact_stiffness_n_m is None:
                raise ValueError("contact_dissipation_s_m (Hunt-Crossley, s/m) needs contact_stiffness_n_m (N/m): "
                                 "the law is F = K x + (B + alpha K x) dx/dt")
        return self


class Wall(_Surface):
    """A vertical slab whose robot-facing surface is the plane ``axis = surface_m`` (base frame)."""

    kind: Literal["wall"]
    axis: Literal["x", "y", "-x", "-y"] = Field(default="x", description="wall normal direction away from robot")
    surface_m: float = Field(gt=0.0, description="distance of the robot-facing surface from the base, m")
    thickness_m: float = Field(default=0.05, gt=0.0, description="slab thickness, m")
    width_m: float = Field(default=2.0, gt=0.0, description="extent along the wall, m")
    height_m: float = Field(default=1.5, gt=0.0, description="extent upwards from z = 0, m")


class Table(_Surface):
    """A horizontal slab whose top surface is at height ``top_m`` (base frame z)."""

    kind: Literal["table"]
    top_m: float = Field(description="height of the table top, m")
    center_xy_m: Vec2 = Field(default=[0.6, 0.0], description="table centre in the base x-y plane, m")
    half_size_xy_m: Vec2 = Field(default=[0.3, 0.5], description="half lengths along x and y, m")
    thickness_m: float = Field(default=0.04, gt=0.0, description="slab thickness, m")


class Box(_Surface):
    """A box with centre ``center_m``, half extents ``half_extents_m`` and orientation ``rpy_rad``."""

    kind: Literal["box"]
    center_m: Vec3 = Field(description="box centre in the base frame, m")
    half_extents_m: Vec3 = Field(description="half side lengths, m")
    rpy_rad: Vec3 = Field(default=[0.0, 0.0, 0.0], description="roll, pitch, yaw, rad")


Obstacle = Annotated[Union[Wall, Table, Box], Field(discriminator="kind")]


#: the mapped workspace the presets are placed in: the Panda's end-effector in its ready pose, where the
#: scale-1 mappings latch the operator's path (the demo figure-eight's centre), slave base frame, m
WORKSPACE_CENTRE_M = (0.307, 0.0, 0.485)
#: the default figure-eight's half extents about that centre (sim-exo: 0.1 m wide in the y-z plane), m
PATH_HALF_EXTENT_M = (0.0, 0.05, 0.018)
#: the Panda hand's reach beyond the end-effector point: half its width along base y (fingers and body), and
#: how far the fingertips hang below it in the ready pose (gripper down), m; measured in pybullet along the
#: default path: a side wall at y = 0.15 m is touched (at 0.16 m, not), a table 0.457 m high is not, 0.458 m is
HAND_HALF_WIDTH_M = 0.103
FINGERTIP_DROP_M = 0.0095
#: how far into each preset surface the default path presses (at its extreme), m
PRESS_M = 0.003
#: a foam-padded surface (polyurethane E ~ 0.3 MPa, 3 cm thick, under a ~2 cm^2 finger pad: k = E A / t ~ 2 kN/m;
#: damping ratio ~0.3 for ~1 kg at the pad): a touch a position-controlled arm can make without an impact
PAD = {"contact_stiffness_n_m": 2e3, "contact_damping_n_s_m": 40.0}
#: a stiff lab table (the contact experiment's, exoframe.experiments.contact: 30 kN/m, 60 N s/m)
STIFF_TABLE = {"contact_stiffness_n_m": 3e4, "contact_damping_n_s_m": 60.0}


def _presets() -> dict[str, list[dict]]:
    cx, cy, cz = WORKSPACE_CENTRE_M
    _, hy, hz = PATH_HALF_EXTENT_M
    side = cy + hy + HAND_HALF_WIDTH_M - PRESS_M  # the hand's side at the path's +y extreme, pressed in
    top = cz - hz - FINGERTIP_DROP_M + PRESS_M  # the fingertips at the path's lowest point, pressed in
    return {
        # a padded wall beside the path (normal +y), touched by the hand at each +y lobe of the figure-eight
        "wall": [{"kind": "wall", "axis": "y", "surface_m": round(side, 4), **PAD}],
        # a stiff table under the hand, touched at the figure's low points: with the slave in its impedance mode
        # (profiles/contact-demo.toml) the touch stays below the contact reflex
        "table": [{"kind": "table", "top_m": round(top, 4), "center_xy_m": [cx, cy], "half_size_xy_m": [0.2, 0.3],
                   **STIFF_TABLE}],
        "box": [{"kind": "box", "center_m": [0.31, 0.085, 0.45], "half_extents_m": [0.04, 0.03, 0.04]}],
    }


#: named scenes (``exoframe run --scene wall``), placed relative to the mapped workspace above so that the
#: default figure-eight touches each: the wall at y = 0.15 m, the table top at z = 0.4605 m (Panda base frame)
PRESETS: dict[str, list[dict]] = _presets()


class SceneConfig(_Strict):
    """The profile's ``[scene]`` table for a simulated slave: a ``preset`` name and/or ``obstacles``."""

    preset: Literal["wall", "table", "box"] | None = Field(default=None, description="a named scene, added "
                                                            "before the listed obstacles")
    obstacles: list[Obstacle] = Field(default_factory=list, description="rigid static obstacles")

    def all_obstacles(self) -> list:
        """The preset's obstacles (validated) followed by the listed ones."""
        pre = SceneConfig.model_validate({"obstacles": PRESETS[self.preset]}).obstacles if self.preset else []
        return list(pre) + list(self.obstacles)


class SceneError(ConfigError):
    """The ``[scene]`` table is invalid; the message names the field and what is allowed."""


def parse_scene(scene: object) -> SceneConfig:
    """A :class:`SceneConfig` from ``None``, a dict (the profile's table) or a ``SceneConfig``."""
    if scene is None:
        return SceneConfig()
    if isinstance(scene, SceneConfig):
        return scene
    if not isinstance(scene, dict):
        raise SceneError(f"scene: expected a table (dict), got {type(scene).__name__}")
    try:
        return SceneConfig.model_validate(scene)
    except ValidationError as err:
        lines = []
        for e in err.errors():
            loc = ".".join(str(x) for x in e["loc"])
            msg = "unknown field (not allowed here)" if e["type"] == "extra_forbidden" else e["msg"]
            lines.append(f"scene.{loc}: {msg}")
        raise SceneError("invalid [scene] table:\n" + "\n".join(lines)
                         + f"\nallowed obstacle kinds: wall, table, box; presets: {', '.join(PRESETS)}") from None


def box_geometry(ob: Wall | Table | Box) -> tuple[list[float], list[float], list[float]]:
    """(centre_m, half_extents_m, rpy_rad) of the box that realises obstacle ``ob``."""
    if isinstance(ob, Box):
        return list(ob.center_m), list(ob.half_extents_m), list(ob.rpy_rad)
    if isinstance(ob, Table):
        c = [ob.center_xy_m[0], ob.center_xy_m[1], ob.top_m - ob.thickness_m / 2]
        return c, [ob.half_size_xy_m[0], ob.half_size_xy_m[1], ob.thickness_m / 2], [0.0, 0.0, 0.0]
    sign = -1.0 if ob.axis.startswith("-") else 1.0
    ax = 0 if ob.axis.endswith("x") else 1
    c = [0.0, 0.0, ob.height_m / 2]
    c[ax] = sign * (ob.surface_m + ob.thickness_m / 2)
    half = [ob.width_m / 2, ob.width_m / 2, ob.height_m / 2]
    half[ax] = ob.thickness_m / 2
    return c, half, [0.0, 0.0, 0.0]
