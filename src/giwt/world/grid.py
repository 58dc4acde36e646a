"""Occupancy grid of a scene (docs/design.md#world): 0.05 m cells, obstacles inflated by r_protect.

Cell (i, j) covers x in [j res, (j+1) res) and y in [i res, (i+1) res): row i is y,
column j is x. A cell is occupied when its centre lies closer than ``inflate`` to an
obstacle or a boundary wall (or inside one when ``inflate`` is 0).
"""

from __future__ import annotations

import numpy as np

from giwt.world.scene import Scene


def world_to_cell(xy, resolution: float = 0.05) -> np.ndarray:
    """(x, y) [m] -> integer (row, col) of the cell holding the point."""
    xy = np.asarray(xy, dtype=float)
    return np.floor(xy[..., ::-1] / resolution).astype(np.int64)


def cell_to_world(rc, resolution: float = 0.05) -> np.ndarray:
    """Integer (row, col) -> (x, y) [m] of the cell centre."""
    rc = np.asarray(rc, dtype=float)
    return (rc[..., ::-1] + 0.5) * resolution


def inflate_distance(scene: Scene, resolution: float = 0.05, walls: bool = True) -> np.ndarray:
    """Clearance [m] of every cell centre to the nearest obstacle (H, W), float32.

    Each obstacle is evaluated only on its bounding window, so the cost grows with the
    obstacles' area rather than with their count times the map area. Clearances are exact
    up to 1 m; farther cells may read larger than the truth (no caller needs them).
    """
    h = int(round(scene.size[1] / resolution))
    w = int(round(scene.size[0] / resolution))
    ys = (np.arange(h) + 0.5) * resolution
    xs = (np.arange(w) + 0.5) * resolution
    dist = np.full((h, w), np.inf, dtype=np.float64)
    if walls:
        dy = np.minimum(ys, scene.size[1] - ys)[:, None]
        dx = np.minimum(xs, scene.size[0] - xs)[None, :]
        dist = np.broadcast_to(np.minimum(dx, dy), (h, w)).copy()
    margin = 1.0  # [m] window margin around each obstacle: clearances up to 1 m are exact
    for o in scene.obstacles:
        x0, y0, x1, y1 = o.extent()
        j0 = max(int(np.floor((x0 - margin) / resolution)), 0)
        j1 = min(int(np.ceil((x1 + margin) / resolution)) + 1, w)
        i0 = max(int(np.floor((y0 - margin) / resolution)), 0)
        i1 = min(int(np.ceil((y1 + margin) / resolution)) + 1, h)
        if j0 >= j1 or i0 >= i1:
            continue
        d = o.distance(xs[None, j0:j1], ys[i0:i1, None])
        np.minimum(dist[i0:i1, j0:j1], d, out=dist[i0:i1, j0:j1])
    return dist


def occupancy_grid(
    scene: Scene, resolution: float = 0.05, inflate: float = 0.0, walls: bool = True
) -> np.ndarray:
    """Boolean occupied grid (H, W): cells within ``inflate`` [m] of an obstacle or wall.

    ``inflate`` must be below 1 m (the exact window of :func:`inflate_distance`).
    """
    if not 0.0 <= inflate < 1.0:
        raise ValueError(f"inflate={inflate!r} [m] must lie in [0, 1)")
    d = inflate_distance(scene, resolution, walls)
    return d <= 0.0 if inflate == 0.0 else d < inflate
