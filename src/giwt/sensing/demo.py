"""Sensing demo on a tiny hard-coded scene: scan, local map, neighbours."""

from __future__ import annotations

import math

import numpy as np

from giwt.sensing.goals import goal_observation
from giwt.sensing.lidar import make_lidar
from giwt.sensing.localmap import local_map
from giwt.sensing.neighbours import comm_neighbours


def main(show: bool = False) -> dict:
    """Scan a one-box, one-cylinder scene from three robots and draw robot 0's local map.

    Args:
        show: plot the local map with matplotlib.

    Returns:
        dict with the scan ``ranges`` (beams,), the ``local_map`` (2, 101, 101), the
        ``neighbours`` matrix (3, 3) and the ``goal`` observation of robot 0.
    """
    from giwt.config import default_cfg
    from giwt.world import Box, Cylinder, Scene

    scene = Scene(obstacles=[Box((10.0, 10.0), (1.0, 2.0), 0.3), Cylinder((8.0, 11.5), 0.5)])
    robots = np.array([[8.5, 10.0], [8.0, 9.0], [10.9, 10.0]])  # [m]; 2 is behind the box
    goal = np.array([13.0, 10.0])  # [m]
    frame_yaw = math.atan2(goal[1] - robots[0, 1], goal[0] - robots[0, 0])
    geometry = scene.geometry(wall_thickness=float(default_cfg().world.wall_thickness))
    with make_lidar(geometry, "fast", 360, 2.5, 0.2) as lidar:
        ranges = lidar.scan(robots[0, 0], robots[0, 1], 0.0)
    image = local_map(ranges, 0.0, frame_yaw, 2.5, 101, 0.05)
    out = {
        "ranges": ranges,
        "local_map": image,
        "neighbours": comm_neighbours(robots, geometry, 2.5, require_los=True),
        "goal": goal_observation(robots[0], goal, geometry, 2.5),
    }
    if show:  # pragma: no cover
        import matplotlib.pyplot as plt

        plt.imshow(image[0] * 2 + image[1], origin="lower")
        plt.title("robot 0 local map (goal frame): 2 occupied, 1 free")
        plt.show()
    return out
