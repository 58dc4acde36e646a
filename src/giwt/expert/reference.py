"""Grid A* in plain Python with ``heapq``: the benchmark baseline and a test oracle.

Same contract and rules as :func:`giwt.expert.shortest_path` (8-connected, straight step
1, diagonal step sqrt(2), no corner cutting, octile heuristic), written the way a careful
Python programmer would: flat lists, a closed set, lazy deletion in the heap.

Source: PythonRobotics A* grid planner,
https://github.com/AtsushiSakai/PythonRobotics/blob/master/PathPlanning/AStar/a_star.py
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from giwt.expert.grid_query import SQRT2, path_length, prepare_query

_MOVES = (
    (-1, 0, 1.0),
    (1, 0, 1.0),
    (0, -1, 1.0),
    (0, 1, 1.0),
    (-1, -1, SQRT2),
    (-1, 1, SQRT2),
    (1, -1, SQRT2),
    (1, 1, SQRT2),
)


def calc_heuristic(i: int, j: int, gi: int, gj: int) -> float:
    """Octile distance [cells] from (i, j) to (gi, gj)."""
    di, dj = abs(i - gi), abs(j - gj)
    return max(di, dj) + (SQRT2 - 1.0) * min(di, dj)


def shortest_path_reference(free, start, goal) -> tuple[np.ndarray | None, float]:
    """Plain-Python heapq A*; same arguments, returns and errors as ``shortest_path``.

    Args:
        free: bool array (H, W), True = free.
        start: (row, col) of the start cell.
        goal: (row, col) of the goal cell.

    Returns:
        ``(path, length)`` with path (K, 2) int rows/cols, or ``(None, inf)``.
    """
    free, s, t, answer = prepare_query(free, start, goal)
    if answer is not None:
        return answer
    h, w = free.shape
    grid = free.ravel().tolist()
    start_i, goal_i = s[0] * w + s[1], t[0] * w + t[1]
    g = {start_i: 0.0}
    parent = {start_i: -1}
    closed = set()
    gi, gj = t
    # entries (f, -g, cell): ties on f go to the deeper node, as in the numba kernel
    heap = [(calc_heuristic(s[0], s[1], gi, gj), -0.0, start_i)]
    while heap:
        _, neg_g, cur = heapq.heappop(heap)
        if cur in closed:
            continue
        closed.add(cur)
        if cur == goal_i:
            break
        gc = -neg_g
        ci, cj = divmod(cur, w)
        for di, dj, cost in _MOVES:
            ni, nj = ci + di, cj + dj
            if not (0 <= ni < h and 0 <= nj < w):
                continue
            nb = ni * w + nj
            if not grid[nb] or nb in closed:
                continue
            if di and dj and not (grid[ni * w + cj] and grid[ci * w + nj]):
                continue  # no corner cutting
            cand = gc + cost
            if cand < g.get(nb, math.inf):
                g[nb] = cand
                parent[nb] = cur
                heapq.heappush(heap, (cand + calc_heuristic(ni, nj, gi, gj), -cand, nb))
    if goal_i not in closed:
        return None, math.inf
    cells = []
    node = goal_i
    while node != -1:
        cells.append(divmod(node, w))
        node = parent[node]
    path = np.array(cells[::-1], dtype=np.int64)
    return path, path_length(path)
