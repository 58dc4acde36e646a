"""Taut version of a grid path by line-of-sight shortcutting (for the expert label).

Many 8-connected paths share the optimal length and differ only in the order of their
straight and diagonal moves, so the lateral offset of one of them 1 m from the start can
point to either side when the first corner lies far ahead and almost straight on. Pulling
the path taut (greedy string pulling: from each anchor, go to the farthest later path
point in line of sight on the same free grid) removes that freedom and leaves the side on
which the path turns around the obstacle.

Line of sight is the exact grid traversal of the segment (every cell it passes through
must be free; through a cell corner, both side cells must be free, as for a diagonal move
without corner cutting).

Sources: J. Amanatides, A. Woo, "A Fast Voxel Traversal Algorithm for Ray Tracing",
Eurographics 1987; string pulling as in A. Botea et al., "Near Optimal Hierarchical
Path-Finding", JoGD 2004, https://webdocs.cs.ualberta.ca/~mmueller/ps/hpastar.pdf
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _is_free(free, i, j) -> bool:
    return 0 <= i < free.shape[0] and 0 <= j < free.shape[1] and free[i, j]


@njit(cache=True)
def segment_free(free, r0, c0, r1, c1) -> bool:
    """Whether the segment between two points in cell units crosses only free cells.

    Args:
        free: bool grid (H, W); cell (i, j) covers rows [i, i + 1) and columns [j, j + 1).
        r0: start point row [cells] (a cell centre is (i + 0.5, j + 0.5)).
        c0: start point column [cells].
        r1: end point row [cells].
        c1: end point column [cells].
    """
    i, j = int(math.floor(r0)), int(math.floor(c0))
    i1, j1 = int(math.floor(r1)), int(math.floor(c1))
    if not _is_free(free, i, j):
        return False
    dr, dc = r1 - r0, c1 - c0
    si = 1 if dr > 0 else -1
    sj = 1 if dc > 0 else -1
    # parameter t in [0, 1] at which the segment crosses the next row / column line
    t_row = ((i + (si > 0)) - r0) / dr if dr != 0 else math.inf
    t_col = ((j + (sj > 0)) - c0) / dc if dc != 0 else math.inf
    dt_row = abs(1.0 / dr) if dr != 0 else math.inf
    dt_col = abs(1.0 / dc) if dc != 0 else math.inf
    n = abs(i1 - i) + abs(j1 - j)
    while n > 0:
        if t_row < t_col:
            i += si
            t_row += dt_row
            n -= 1
        elif t_col < t_row:
            j += sj
            t_col += dt_col
            n -= 1
        else:  # through a corner: both side cells must be free (no corner cutting)
            if not (_is_free(free, i + si, j) and _is_free(free, i, j + sj)):
                return False
            i += si
            j += sj
            t_row += dt_row
            t_col += dt_col
            n -= 2
        if not _is_free(free, i, j):
            return False
    return True


@njit(cache=True)
def taut_vertices(free, pts) -> np.ndarray:
    """Indices of the points kept by greedy string pulling along a free polyline.

    Args:
        free: bool grid (H, W).
        pts: (K, 2) polyline points (row, col) [cells], consecutive ones in line of sight.

    Returns:
        Increasing indices into ``pts``, first 0 and last K - 1.
    """
    k = pts.shape[0]
    keep = np.empty(k, dtype=np.int64)
    keep[0] = 0
    m = 1
    a = 0
    while a < k - 1:
        j = a + 1
        while j + 1 < k and segment_free(free, pts[a, 0], pts[a, 1], pts[j + 1, 0], pts[j + 1, 1]):
            j += 1
        keep[m] = j
        m += 1
        a = j
    return keep[:m]


def densify(vertices: np.ndarray, step: float) -> np.ndarray:
    """Points every ``step`` along a polyline, its vertices included, (M, 2)."""
    out = [vertices[:1]]
    for a, b in zip(vertices[:-1], vertices[1:], strict=True):
        n = max(int(math.ceil(math.dist(a, b) / step)), 1)
        t = np.arange(1, n + 1)[:, None] / n
        out.append(a + t * (b - a))
    return np.concatenate(out)
