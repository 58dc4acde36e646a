"""Expert turn labels from the optimal grid path (docs/design.md#expert-label).

The expert plans the exact shortest path on the occupancy grid inflated by r_protect and
reads the side on which it leaves: in the goal frame (+x from the start toward the goal,
+y to the left) the label is the sign of the path's lateral offset at the first path
point farther than ``expert.label_dist`` from the start, +1 = left and -1 = right, as in
the paper's Table III (Turn = 1 left, Turn = -1 right).

The grid path is first pulled taut (``expert.label_path: taut``, the default; ``grid``
reads the raw cell path): equal-length grid paths differ in the order of their straight
and diagonal moves, which can put the 1 m point on the wrong side when the first corner
lies far ahead and almost straight on (see :mod:`giwt.expert.taut`).

Source: the GIWT paper, Section III-C ("the directions taken by the shortest path
planned using the A* algorithm on the global map are used as data labels").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from omegaconf import DictConfig

from giwt.expert.astar import shortest_path
from giwt.expert.grid_query import check_free
from giwt.expert.taut import densify, taut_vertices

#: The paths a label can be read from (``expert.label_path``, docs/design.md#expert-label).
LABEL_PATHS = ("taut", "grid")

#: Lateral offsets [m] smaller than this count as zero (rounding of exactly 0).
ZERO_OFFSET = 1e-9


class UnreachableGoalError(ValueError):
    """The goal cannot be reached from the start on the inflated grid."""


@dataclass(frozen=True)
class ExpertLabel:
    """The expert's answer at one pose.

    Attributes:
        label: +1 left, -1 right, 0 when the goal is unreachable.
        length_m: shortest path length [m] on the inflated grid, inf when unreachable.
        path_xy: (K, 2) path cell centres [m] from start to goal, None when unreachable.
    """

    label: int
    length_m: float
    path_xy: np.ndarray | None


def expert_free_grid(scene, cfg: DictConfig) -> np.ndarray:
    """The expert's free grid (H, W): not within r_protect of an obstacle or wall.

    Args:
        scene: a :class:`giwt.world.Scene`.
        cfg: config for ``world.resolution`` and ``robot.r_protect``.
    """
    from giwt.world import occupancy_grid

    return ~occupancy_grid(scene, float(cfg.world.resolution), float(cfg.robot.r_protect))


def snap_to_free(free: np.ndarray, xy, resolution: float, max_cells: int) -> tuple | None:
    """The cell of ``xy``, or the free cell nearest to ``xy`` within ``max_cells``.

    A robot clear of the obstacles by r_protect can still have its cell centre a little
    inside the inflated band; it snaps to the nearest free cell (by the distance from
    ``xy`` to the cell centres, ties to the lowest row, then column).

    Args:
        free: bool grid (H, W).
        xy: point (x, y) [m].
        resolution: cell size [m].
        max_cells: largest row/column offset searched [cells].

    Returns:
        (row, col) of a free cell, or None when none lies that close.
    """
    i, j = (int(v) for v in np.floor(np.asarray(xy, dtype=float)[::-1] / resolution))
    h, w = free.shape
    if 0 <= i < h and 0 <= j < w and free[i, j]:
        return i, j
    i0, i1 = max(i - max_cells, 0), min(i + max_cells + 1, h)
    j0, j1 = max(j - max_cells, 0), min(j + max_cells + 1, w)
    if i0 >= i1 or j0 >= j1:
        return None
    rows, cols = np.nonzero(free[i0:i1, j0:j1])
    if rows.size == 0:
        return None
    rows, cols = rows + i0, cols + j0
    d2 = ((cols + 0.5) * resolution - xy[0]) ** 2 + ((rows + 0.5) * resolution - xy[1]) ** 2
    k = int(np.argmin(d2))  # np.nonzero is row-major: ties go to the lowest row, column
    return int(rows[k]), int(cols[k])


def label_from_path(
    path_xy: np.ndarray, start_xy, goal_xy, label_dist: float, straight_label: int
) -> int:
    """Turn label of a path (docs/design.md#expert-label): +1 left, -1 right.

    The sign of the lateral offset (goal frame) at the first point farther than
    ``label_dist`` from the start; when that offset is zero, the next point with a
    non-zero offset; ``straight_label`` when no later point leaves the line.

    Args:
        path_xy: (K, 2) path points [m].
        start_xy: start (x, y) [m], the goal frame's origin.
        goal_xy: goal (x, y) [m], on the frame's +x axis.
        label_dist: distance from the start [m] at which the label is read.
        straight_label: label when the path never leaves the start-goal line.

    Raises:
        ValueError: when start and goal coincide (no goal frame).
    """
    s = np.asarray(start_xy, dtype=float)
    u = np.asarray(goal_xy, dtype=float) - s
    norm = math.hypot(u[0], u[1])
    if norm == 0.0:
        raise ValueError(f"start_xy={tuple(s)} and goal_xy coincide: no goal frame")
    u /= norm
    rel = np.asarray(path_xy, dtype=float) - s
    lateral = u[0] * rel[:, 1] - u[1] * rel[:, 0]  # [m] +y = left of the start-goal line
    beyond = np.flatnonzero(np.hypot(rel[:, 0], rel[:, 1]) > label_dist)
    if beyond.size:
        later = lateral[beyond[0] :]
        off = later[np.abs(later) > ZERO_OFFSET]
        if off.size:
            return 1 if off[0] > 0 else -1
    return int(straight_label)


def expert_label(
    scene, start_xy, goal_xy, free: np.ndarray | None = None, *, cfg: DictConfig
) -> ExpertLabel:
    """The expert's turn label and optimal path at one pose (docs/design.md#expert-label).

    Args:
        scene: a :class:`giwt.world.Scene`.
        start_xy: robot position (x, y) [m].
        goal_xy: goal position (x, y) [m].
        free: the inflated free grid of ``scene`` (``expert_free_grid``), to reuse across
            the robots of one scene; computed when None.
        cfg: config for ``world.resolution``, ``robot.r_protect``, ``expert.label_dist``,
            ``expert.snap_cells``, ``expert.straight_label`` and ``expert.label_path``.

    Returns:
        An :class:`ExpertLabel`; label 0, length inf and path None when the goal cannot
        be reached (also when start or goal has no free cell within snap_cells).

    Raises:
        ValueError: when ``free`` does not match the scene's grid, start and goal
            coincide, or ``expert.label_path`` is unknown.
    """
    label_path = str(cfg.expert.label_path)
    if label_path not in LABEL_PATHS:
        raise ValueError(f"expert.label_path={label_path!r}: must be one of {LABEL_PATHS}")
    res = float(cfg.world.resolution)  # [m]
    shape = (int(round(scene.size[1] / res)), int(round(scene.size[0] / res)))
    if free is None:
        free = expert_free_grid(scene, cfg)
    free = check_free(free)
    if free.shape != shape:
        raise ValueError(
            f"free: shape {free.shape} does not match the scene grid {shape} "
            f"at world.resolution={res}"
        )
    start_xy = np.asarray(start_xy, dtype=float)
    goal_xy = np.asarray(goal_xy, dtype=float)
    if np.array_equal(start_xy, goal_xy):
        raise ValueError(f"start_xy={tuple(start_xy)} and goal_xy coincide: no goal frame")
    snap = int(cfg.expert.snap_cells)
    s = snap_to_free(free, start_xy, res, snap)
    g = snap_to_free(free, goal_xy, res, snap)
    if s is None or g is None:
        return ExpertLabel(0, math.inf, None)
    path, length = shortest_path(free, s, g)
    if path is None:
        return ExpertLabel(0, math.inf, None)
    path_xy = (path[:, ::-1] + 0.5) * res  # cell centres [m]
    label_xy = path_xy
    if label_path == "taut":
        pts = path + 0.5  # (row, col) [cells]
        if tuple(np.floor(start_xy[::-1] / res).astype(int)) == s:
            pts[0] = start_xy[::-1] / res  # pull taut from the robot itself, not its cell
        keep = taut_vertices(free, pts)
        label_xy = densify(pts[keep][:, ::-1] * res, 0.5 * res)
    label = label_from_path(
        label_xy, start_xy, goal_xy, float(cfg.expert.label_dist), int(cfg.expert.straight_label)
    )
    return ExpertLabel(label, length * res, path_xy)


def turn_label(scene, start_xy, goal_xy, free: np.ndarray | None = None, *, cfg: DictConfig) -> int:
    """The expert's turn at one pose: +1 left, -1 right (docs/design.md#expert-label).

    Args:
        scene: a :class:`giwt.world.Scene`.
        start_xy: robot position (x, y) [m].
        goal_xy: goal position (x, y) [m].
        free: the inflated free grid to reuse (computed when None).
        cfg: config as for :func:`expert_label`.

    Raises:
        UnreachableGoalError: when the goal cannot be reached from the start.
    """
    result = expert_label(scene, start_xy, goal_xy, free, cfg=cfg)
    if result.label == 0:
        raise UnreachableGoalError(
            f"goal {tuple(float(v) for v in goal_xy)} cannot be reached from start "
            f"{tuple(float(v) for v in start_xy)} on the grid inflated by r_protect"
        )
    return result.label
