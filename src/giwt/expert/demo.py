"""Expert demo on a tiny hard-coded scene: key point, optimal path, label."""

from __future__ import annotations

import math

import numpy as np


def main(show: bool = False) -> dict:
    """Label a robot that faces a wall whose opening lies on its left.

    The wall at x = 10 m spans y in [0, 14] m; the robot at (9, 10) m heads for (13, 10) m,
    so the optimal path leaves to the left (+1) through the gap above y = 14 m.

    Args:
        show: plot the inflated grid and the path with matplotlib.

    Returns:
        dict with ``key_point`` (bool), ``label`` (int), ``length_m`` (float) and
        ``path_xy`` ((K, 2) [m]).
    """
    from giwt.config import default_cfg
    from giwt.expert.keypoints import is_key_point
    from giwt.expert.label import expert_free_grid, expert_label
    from giwt.sensing import make_lidar
    from giwt.world import Box, Scene

    scene = Scene(obstacles=[Box((10.0, 7.0), (0.4, 14.0), 0.0)])
    start, goal = np.array([9.0, 10.0]), np.array([13.0, 10.0])  # [m]
    yaw = math.atan2(goal[1] - start[1], goal[0] - start[0])  # [rad] faces the goal
    cfg = default_cfg()  # a demo: the repository's config
    with make_lidar(
        scene,
        "fast",
        360,
        2.5,
        0.2,  # as the sensing demo
        wall_thickness=float(cfg.world.wall_thickness),
    ) as lidar:
        ranges = lidar.scan(start[0], start[1], yaw)
    free = expert_free_grid(scene, cfg)
    result = expert_label(scene, start, goal, free=free, cfg=cfg)
    key = is_key_point(ranges, yaw, start, goal, cfg.robot.r_protect, cfg.expert.key_dist)
    out = {
        "key_point": key,
        "label": result.label,
        "length_m": result.length_m,
        "path_xy": result.path_xy,
    }
    if show:  # pragma: no cover
        import matplotlib.pyplot as plt

        plt.imshow(free, origin="lower", extent=(0, scene.size[0], 0, scene.size[1]))
        plt.plot(result.path_xy[:, 0], result.path_xy[:, 1], "r-")
        plt.title(f"expert label {result.label:+d}, {result.length_m:.2f} m")
        plt.show()
    return out
