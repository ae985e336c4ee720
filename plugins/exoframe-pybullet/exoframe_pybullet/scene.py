"""The scene tables, moved to the public surface (:mod:`exoframe.kinds.scene`); re-exported for old imports."""

from exoframe.kinds.scene import (
    PRESETS,
    Box,
    Obstacle,
    SceneConfig,
    SceneError,
    Table,
    Wall,
    box_geometry,
    parse_scene,
)

__all__ = ["PRESETS", "Box", "Obstacle", "SceneConfig", "SceneError", "Table", "Wall", "box_geometry",
           "parse_scene"]
