"""Sensing stage: lidar backends, local maps, line of sight, goals and neighbours.

See docs/design.md#sensing.

- :func:`make_lidar` builds a lidar of a registered backend (:data:`BACKENDS`: ``fast``,
  numba, or ``pybullet``) with ``sensor_msgs/LaserScan`` conventions;
  :func:`lidar_from_cfg` the one ``cfg.sensor`` describes.
- :func:`cast_rays`, :func:`line_of_sight` and :func:`los_matrix` are the exact 2D ray
  kernels (:mod:`giwt.sensing.raycast`) that the fast lidar and the rest share.
- :func:`local_map` / :func:`local_maps` rasterise scans into the goal frame.
- :func:`comm_neighbours` (docs/design.md#communication-graph), :func:`cell_index` (the
  7 x 7 neighbour grid),
  :func:`observe_goals` / :func:`goal_observation` (what a robot knows of its goal).
- :func:`random_free_poses` draws poses in the free space (tests and benchmarks).

Teammates are not drawn into the obstacle scan by default (``sensor.robots_in_scan``,
docs/design.md#robots-in-the-scan); :func:`scan_team` draws them when that flag is set.
"""

from giwt.sensing.demo import main
from giwt.sensing.goals import goal_observation, goals_in_view, observe_goals
from giwt.sensing.lidar import (
    BACKENDS,
    BulletLidar,
    FastLidar,
    Lidar,
    beam_offsets,
    lidar_from_cfg,
    make_lidar,
    scan_team,
)
from giwt.sensing.localmap import local_map, local_maps
from giwt.sensing.neighbours import cell_index, comm_neighbours, to_frame
from giwt.sensing.raycast import cast_rays, line_of_sight, los_matrix
from giwt.sensing.sampling import random_free_poses

__all__ = [
    "BACKENDS",
    "BulletLidar",
    "FastLidar",
    "Lidar",
    "beam_offsets",
    "cast_rays",
    "cell_index",
    "comm_neighbours",
    "goal_observation",
    "goals_in_view",
    "lidar_from_cfg",
    "line_of_sight",
    "local_map",
    "local_maps",
    "los_matrix",
    "main",
    "make_lidar",
    "observe_goals",
    "random_free_poses",
    "scan_team",
    "to_frame",
]
