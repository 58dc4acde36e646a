"""Teammates, communication links and the 7 x 7 cell grid (docs/design.md#sensing).

Line of sight is the exact segment test of :mod:`giwt.sensing.raycast` against the obstacles
and walls (robots do not block it). Communication (docs/design.md#communication-graph): j is a
neighbour of i when r_ij < ``comm.r_com`` and, when ``comm.require_los``, j is in line of
sight of i.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from giwt.config.base import GRID_CELLS
from giwt.sensing.raycast import prepared_geometry, segment_blocked


def comm_neighbours(
    positions: np.ndarray, geometry, r_com: float, require_los: bool = True
) -> np.ndarray:
    """Communication graph (docs/design.md#communication-graph).

    Args:
        positions: (N, 2) robot positions [m].
        geometry: the scene geometry tuple (boxes, circles).
        r_com: communication range [m]; a link needs r_ij < r_com.
        require_los: also require line of sight (``comm.require_los``).

    Returns:
        (N, N) bool adjacency, symmetric, diagonal False.
    """
    positions = np.ascontiguousarray(np.asarray(positions, dtype=np.float64).reshape(-1, 2))
    boxes, circles = prepared_geometry(geometry)
    adj = np.zeros((positions.shape[0], positions.shape[0]), dtype=np.bool_)
    _comm_kernel(positions, boxes, circles, float(r_com), bool(require_los), adj)
    return adj


@njit(cache=True)
def _comm_kernel(positions, boxes, circles, r_com, require_los, out):  # pragma: no cover
    """Fill the symmetric (N, N) adjacency of :func:`comm_neighbours` (diagonal False).

    A pair is linked when its distance sqrt(dx^2 + dy^2) < r_com and, with ``require_los``,
    its squared distance is within r_com^2 and the segment is not blocked (the tests of
    :func:`giwt.sensing.raycast.los_matrix`, in the same floating-point order).
    """
    bl = np.empty((boxes.shape[0], 6))
    cl = np.empty((circles.shape[0], 3))
    n = positions.shape[0]
    r2 = r_com * r_com
    for i in range(n):
        for j in range(i + 1, n):
            dx = positions[j, 0] - positions[i, 0]
            dy = positions[j, 1] - positions[i, 1]
            s = dx * dx + dy * dy
            if not math.sqrt(s) < r_com:
                continue
            if require_los and (
                s > r2
                or segment_blocked(
                    positions[i, 0],
                    positions[i, 1],
                    positions[j, 0],
                    positions[j, 1],
                    boxes,
                    circles,
                    bl,
                    cl,
                )
            ):
                continue
            out[i, j] = True
            out[j, i] = True


def to_frame(points: np.ndarray, origin, frame_yaw: float) -> np.ndarray:
    """Coordinates of world points in the frame at ``origin`` rotated by ``frame_yaw``.

    Args:
        points: (..., 2) world points [m].
        origin: (2,) frame origin [m] (the deciding robot).
        frame_yaw: frame x-axis direction [rad] (toward the deciding robot's goal).

    Returns:
        (..., 2) frame coordinates [m]: x along the goal direction, y to its left.
    """
    rel = np.asarray(points, dtype=np.float64) - np.asarray(origin, dtype=np.float64)
    c, s = math.cos(frame_yaw), math.sin(frame_yaw)
    return np.stack(
        [c * rel[..., 0] + s * rel[..., 1], -s * rel[..., 0] + c * rel[..., 1]], axis=-1
    )


def cell_index(rel_xy: np.ndarray, half_width: float) -> np.ndarray:
    """Index (0..48) of the 7 x 7 grid cell over [-h, h]^2 holding each point (h: half_width).

    The graphs use h = comm.r_com, the range within which a neighbour can be.
    col = floor((x + h) / (2 h / 7)) and row likewise from y, both clipped to
    0..6; index = row * 7 + col, so the origin is cell 24 and +x (toward the goal)
    increases the column.

    Args:
        rel_xy: (..., 2) positions in the deciding robot's goal frame [m].
        half_width: half width h of the grid [m].

    Returns:
        (...) int64 cell indices.
    """
    rel = np.asarray(rel_xy, dtype=np.float64)
    cell = 2.0 * half_width / GRID_CELLS
    col = np.clip(np.floor((rel[..., 0] + half_width) / cell), 0, GRID_CELLS - 1).astype(np.int64)
    row = np.clip(np.floor((rel[..., 1] + half_width) / cell), 0, GRID_CELLS - 1).astype(np.int64)
    return row * GRID_CELLS + col
