"""World stage: scenes, their JSON format, generation, and the occupancy grid.

See docs/design.md#world.
"""

from giwt.world.generate import SceneParams, generate_scene, scene_seed
from giwt.world.grid import cell_to_world, inflate_distance, occupancy_grid, world_to_cell
from giwt.world.scene import Box, Cylinder, Robot, Scene, SceneFormatError

__all__ = [
    "Box",
    "Cylinder",
    "Robot",
    "Scene",
    "SceneFormatError",
    "SceneParams",
    "cell_to_world",
    "generate_scene",
    "inflate_distance",
    "occupancy_grid",
    "scene_seed",
    "world_to_cell",
]
