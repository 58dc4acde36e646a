"""Sensing stage (SPEC 2): lidar backends, local maps, line of sight and neighbours.

- :func:`make_lidar` builds a ``fast`` (numba) or ``pybullet`` lidar with
  ``sensor_msgs/LaserScan`` conventions; :func:`cast_rays` is the exact 2D caster.
- :func:`local_map` / :func:`local_maps` rasterise scans into the goal frame.
- :func:`line_of_sight`, :func:`los_matrix`, :func:`comm_neighbours` (SPEC D5),
  :func:`goal_observation` and :func:`cell_index` (the 7 x 7 neighbour grid).
- :func:`benchmark_lidar` measures both backends' rays per second (SPEC 9).

Teammates are not drawn into the obstacle scan by default (SPEC D4,
``sensor.robots_in_scan``); :func:`scan_team` draws them when that flag is set.
"""

from giwt.sensing.bench import benchmark_lidar, random_free_poses
from giwt.sensing.demo import main
from giwt.sensing.fast import FastLidar, cast_rays, line_of_sight, los_matrix
from giwt.sensing.lidar import BACKENDS, Lidar, beam_offsets, make_lidar, scan_team
from giwt.sensing.localmap import local_map, local_maps
from giwt.sensing.neighbours import cell_index, comm_neighbours, goal_observation, to_frame

__all__ = [
    "BACKENDS",
    "FastLidar",
    "Lidar",
    "beam_offsets",
    "benchmark_lidar",
    "cast_rays",
    "cell_index",
    "comm_neighbours",
    "goal_observation",
    "line_of_sight",
    "local_map",
    "local_maps",
    "los_matrix",
    "main",
    "make_lidar",
    "random_free_poses",
    "scan_team",
    "to_frame",
]
