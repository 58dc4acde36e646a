"""Key points of the expert data: is the way to the goal blocked? (docs/design.md#key-points).

A robot at a key point faces its goal and sees an obstacle straight ahead: some lidar
hit lies in the corridor of half-width r_protect along the line to the goal, within
``expert.key_dist``, and the goal lies beyond that obstacle. Only key points become
samples, as in the paper's expert data ("only the data of robots with obstacles in the
safe area directly in front are selected").

Source: the GIWT paper, Section III-C (expert data generation).
"""

from __future__ import annotations

import math

import numpy as np


def corridor_hits(ranges, yaw: float, pos, goal) -> np.ndarray:
    """Lidar hit points in the goal frame, (N, 2) [m]: +x toward the goal, +y left.

    Args:
        ranges: (beams,) ranges [m]; beam k points at ``yaw - pi + 2 pi k / beams``
            (docs/design.md#sensing), +inf (or any non-finite value) = no return.
        yaw: heading [rad] at which the scan was taken.
        pos: robot position (x, y) [m].
        goal: goal position (x, y) [m].

    Raises:
        ValueError: when ``ranges`` is not a non-empty 1-D array.
    """
    r = np.asarray(ranges, dtype=np.float64)
    if r.ndim != 1 or r.size == 0:
        raise ValueError(f"ranges: must be a non-empty 1-D scan, got shape {r.shape}")
    beams = r.size
    hit = np.isfinite(r)
    bearing = math.atan2(goal[1] - pos[1], goal[0] - pos[0])  # [rad] goal direction
    rel = yaw - math.pi + 2.0 * math.pi * np.arange(beams)[hit] / beams - bearing
    return np.column_stack([r[hit] * np.cos(rel), r[hit] * np.sin(rel)])


def is_key_point(ranges, yaw: float, pos, goal, r_protect: float, key_dist: float) -> bool:
    """Whether a robot facing its goal is blocked straight ahead (docs/design.md#key-points).

    The scan is expected to be taken facing the goal (``yaw`` = goal bearing); the
    corridor is laid along the line to the goal either way.

    Args:
        ranges: (beams,) lidar ranges [m], +inf = no return.
        yaw: heading of the scan [rad].
        pos: robot position (x, y) [m].
        goal: goal position (x, y) [m].
        r_protect: corridor half-width [m] (``robot.r_protect``).
        key_dist: how far ahead to look [m] (``expert.key_dist``).

    Returns:
        True when some hit has 0 < x <= key_dist and |y| <= r_protect in the goal frame
        and the goal is farther than the nearest such hit.
    """
    p = corridor_hits(ranges, yaw, pos, goal)
    ahead = (p[:, 0] > 0.0) & (p[:, 0] <= key_dist) & (np.abs(p[:, 1]) <= r_protect)
    if not ahead.any():
        return False
    goal_dist = math.hypot(goal[0] - pos[0], goal[1] - pos[1])  # [m]
    return bool(goal_dist > p[ahead, 0].min())
