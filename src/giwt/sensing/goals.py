"""What a robot knows of its goal: the bearing always, the distance when in view.

See docs/design.md#sensing.

The goal is in view when it lies within r_fov and the ray from the robot toward it
reaches it (:func:`giwt.sensing.cast_rays`: an obstacle holding the robot is ignored, as
by the lidar). :func:`observe_goals` is the team's batched form that the rollouts call
every tick; :func:`goal_observation` is one robot's.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from giwt.sensing.raycast import cast_one, prepared_geometry


def goals_in_view(
    positions: np.ndarray, goals: np.ndarray, geometry, r_fov: float
) -> tuple[np.ndarray, np.ndarray]:
    """World-frame goal bearings [rad] and the distances [m] of the goals in view.

    Args:
        positions: (N, 2) robot positions [m].
        goals: (N, 2) goal positions [m].
        geometry: the scene geometry tuple (boxes, circles).
        r_fov: sensing range [m].

    Returns:
        (bearing (N,) [rad] in the world frame, distance (N,) [m], NaN when not in view).
    """
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    dx, dy = goals[:, 0] - positions[:, 0], goals[:, 1] - positions[:, 1]
    world = np.arctan2(dy, dx)
    dist = np.hypot(dx, dy)
    seen = np.empty(len(dist))
    boxes, circles = prepared_geometry(geometry)
    _seen_kernel(positions, world, dist, boxes, circles, float(r_fov), seen)
    return world, seen


@njit(cache=True)
def _seen_kernel(positions, world, dist, boxes, circles, r_fov, seen):  # pragma: no cover
    """seen[i] = dist[i] when the goal is within r_fov and the ray toward it reaches it
    (the cast of :func:`giwt.sensing.cast_rays`), else NaN.
    """
    bl = np.empty((boxes.shape[0], 6))
    cl = np.empty((circles.shape[0], 3))
    for i in range(positions.shape[0]):
        seen[i] = np.nan
        if (
            dist[i] <= r_fov
            and cast_one(positions[i, 0], positions[i, 1], world[i], boxes, circles, r_fov, bl, cl)
            >= dist[i]
        ):
            seen[i] = dist[i]


def observe_goals(
    poses: np.ndarray, goals: np.ndarray, geometry, r_fov: float
) -> tuple[np.ndarray, np.ndarray]:
    """Goal bearings in each robot's body frame [rad] and distances [m] (NaN when not in view).

    Args:
        poses: (N, 3) robot poses [x [m], y [m], yaw [rad]].
        goals: (N, 2) goal positions [m].
        geometry: the scene geometry tuple (boxes, circles).
        r_fov: sensing range [m].
    """
    world, seen = goals_in_view(poses[:, :2], goals, geometry, r_fov)
    bearing = (world - poses[:, 2] + np.pi) % (2 * np.pi) - np.pi
    return bearing, seen


def goal_observation(pos, goal, geometry, r_fov: float) -> tuple[float, float | None]:
    """One robot's goal observation (docs/design.md#sensing).

    Args:
        pos: (2,) robot position [m].
        goal: (2,) goal position [m].
        geometry: the scene geometry tuple (boxes, circles).
        r_fov: sensing range [m].

    Returns:
        (bearing [rad] in the world frame, always known; distance [m] when the goal is
        within r_fov and in line of sight, else None).
    """
    world, seen = goals_in_view(
        np.asarray(pos, dtype=np.float64).reshape(1, 2),
        np.asarray(goal, dtype=np.float64).reshape(1, 2),
        geometry,
        r_fov,
    )
    return float(world[0]), None if np.isnan(seen[0]) else float(seen[0])
