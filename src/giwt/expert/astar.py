"""Grid shortest path: A* over jump points, compiled with numba.

See docs/design.md#key-points-and-labels.

Exact 8-connected shortest paths on a boolean free grid under the MovingAI rules
(straight step 1, diagonal step sqrt(2), a diagonal step only when both orthogonal
cells it passes between are free). The search is A* with the octile-distance heuristic
(consistent for these costs) and an indexed binary heap with decrease-key, run over
jump points instead of single cells: Jump Point Search prunes the symmetric paths of a
uniform-cost grid and only puts the turning points of canonical paths in the heap, so it
returns the same optimal lengths as plain A* while touching far fewer heap entries.
With corner cutting forbidden, a diagonal move has no forced neighbours and a straight
move has one where a side cell is free but the side cell behind it is blocked (Harabor
and Grastien 2014). Ties on f are broken toward the smaller heuristic (deeper nodes).

Float safety: every path cost has the form a + b sqrt(2) with integer a, b; two distinct
costs on a grid of N cells differ by far more than the rounding error of the summed g
values, so float comparisons never pick a longer path. The returned length is recomputed
from the step counts of the final path, so equal paths give the identical float.

Sources: P. E. Hart, N. J. Nilsson, B. Raphael, "A Formal Basis for the Heuristic
Determination of Minimum Cost Paths", IEEE TSSC 4(2), 1968; D. Harabor, A. Grastien,
"Online Graph Pruning for Pathfinding on Grid Maps", AAAI 2011, and "Improving Jump
Point Search", ICAPS 2014, https://harablog.wordpress.com/2011/09/07/jump-point-search/ ;
the no-corner-cutting rules as in PathFinding.js,
https://github.com/qiao/PathFinding.js/blob/master/src/finders/JPFMoveDiagonallyIfNoObstacles.js
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from giwt.expert.grid_query import path_length, prepare_query

_SQRT2 = math.sqrt(2.0)
_OCTILE = _SQRT2 - 1.0


@njit(cache=True, inline="always")
def _octile(a: int, b: int, w2: int) -> float:
    """Octile distance [cells] between flat cells a and b of a grid with w2 columns."""
    ar = a // w2
    br = b // w2
    dr = abs(ar - br)
    dc = abs((a - ar * w2) - (b - br * w2))
    if dr < dc:
        return dc + _OCTILE * dr
    return dr + _OCTILE * dc


@njit(cache=True)
def _jump_straight(pad, x, off, side, goal):
    """Walk from x by ``off`` until a jump point (goal or forced neighbour) or a wall.

    ``side`` is the perpendicular offset. Forced neighbour without corner cutting: a free
    side cell whose counterpart one step back is blocked. Returns the cell or -1.
    """
    while True:
        x += off
        if not pad[x]:
            return -1
        if x == goal:
            return x
        if (pad[x + side] and not pad[x - off + side]) or (
            pad[x - side] and not pad[x - off - side]
        ):
            return x


@njit(cache=True)
def _jump_diag(pad, x, offr, offc, w2, goal):
    """Walk diagonally (row offset ``offr``, column offset ``offc``) from x.

    Each step needs both orthogonal cells free (no corner cutting). A cell is a jump point
    when it is the goal or a straight jump from it along either component finds one. Returns
    the cell or -1.
    """
    while True:
        if not (pad[x + offr] and pad[x + offc] and pad[x + offr + offc]):
            return -1
        x += offr + offc
        if x == goal:
            return x
        if (
            _jump_straight(pad, x, offc, w2, goal) >= 0
            or _jump_straight(pad, x, offr, 1, goal) >= 0
        ):
            return x


@njit(cache=True)
def _sift_up(heap, pos, hf, hh, node, k):
    """Move ``node`` up from heap slot k. Order: smaller f, then smaller h."""
    f = hf[node]
    h = hh[node]
    while k > 0:
        p = (k - 1) >> 1
        q = heap[p]
        if f < hf[q] or (f == hf[q] and h < hh[q]):
            heap[k] = q
            pos[q] = k
            k = p
        else:
            break
    heap[k] = node
    pos[node] = k


@njit(cache=True)
def _pop(heap, pos, hf, hh, n):
    """Remove and return the top of a heap holding n entries."""
    top = heap[0]
    n -= 1
    if n > 0:
        node = heap[n]
        f = hf[node]
        h = hh[node]
        k = 0
        while True:
            c = 2 * k + 1
            if c >= n:
                break
            r = c + 1
            if r < n:
                a = heap[r]
                b = heap[c]
                if hf[a] < hf[b] or (hf[a] == hf[b] and hh[a] < hh[b]):
                    c = r
            child = heap[c]
            if hf[child] < f or (hf[child] == f and hh[child] < h):
                heap[k] = child
                pos[child] = k
                k = c
            else:
                break
        heap[k] = node
        pos[node] = k
    return top


@njit(cache=True)
def _successor_dirs(pad, cur, par, w2, dirs):
    """Fill ``dirs`` with the flat step offsets to search from ``cur``; return count."""
    nd = 0
    if par < 0:  # the start: all 8 directions
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                if dr != 0 or dc != 0:
                    dirs[nd] = dr * w2 + dc
                    nd += 1
        return nd
    cr = cur // w2
    qr = par // w2
    pr = cr - qr
    pc = (cur - cr * w2) - (par - qr * w2)
    dr = (pr > 0) - (pr < 0)
    dc = (pc > 0) - (pc < 0)
    if dr != 0 and dc != 0:  # diagonal: the two components and the diagonal itself
        dirs[0] = dr * w2
        dirs[1] = dc
        dirs[2] = dr * w2 + dc
        return 3
    step, sides = (dc, (-w2, w2)) if dc != 0 else (dr * w2, (-1, 1))
    dirs[0] = step
    nd = 1
    for s in sides:  # free sides (a superset of the forced ones: still exact)
        if pad[cur + s]:
            dirs[nd] = s
            dirs[nd + 1] = s + step
            nd += 2
    return nd


@njit(cache=True)
def _jump(pad, cur, d, w2, goal):
    """Jump from ``cur`` along the flat offset ``d`` (one of the 8 moves)."""
    if d == 1 or d == -1:
        return _jump_straight(pad, cur, d, w2, goal)
    if d == w2 or d == -w2:
        return _jump_straight(pad, cur, d, 1, goal)
    offc = 1 if (d == w2 + 1 or d == 1 - w2) else -1
    return _jump_diag(pad, cur, d - offc, offc, w2, goal)


@njit(cache=True)
def _unroll(parent, start, goal, w2):
    """Cells (flat indices) of the path, expanding each straight/diagonal segment."""
    k = 1
    node = goal
    while node != start:
        p = parent[node]
        nr = node // w2
        qr = p // w2
        k += max(abs(nr - qr), abs((node - nr * w2) - (p - qr * w2)))
        node = p
    out = np.empty(k, dtype=np.int64)
    t = k - 1
    out[t] = goal
    node = goal
    while node != start:
        p = parent[node]
        nr = node // w2
        qr = p // w2
        sr = (qr > nr) - (qr < nr)
        dc = (p - qr * w2) - (node - nr * w2)
        step = sr * w2 + ((dc > 0) - (dc < 0))
        x = node
        while x != p:
            x += step
            t -= 1
            out[t] = x
        node = p
    return out


@njit(cache=True)
def jps_kernel(pad, w2, start, goal, g, hf, hh, parent, stamp, heap, pos, gen):
    """A* over jump points on a flat bool grid ``pad`` with a blocked one-cell border.

    The work arrays have length >= pad.size and are reused across calls without
    clearing: a cell's entries belong to this search only when ``stamp`` >= ``gen``
    (``gen`` = open, ``gen + 1`` = closed), so a query costs what it explores, not the
    grid size.

    Args:
        pad: flat bool grid, (H + 2) x w2 with w2 = W + 2, border cells False.
        w2: its row length.
        start: flat index of the start cell (free).
        goal: flat index of the goal cell (free).
        g: work array, cost [cells] from start of each reached cell.
        hf: work array, f = g + h heap key of each open cell.
        hh: work array, octile heuristic h to the goal of each reached cell.
        parent: work array, previous jump point of each reached cell (-1 at start).
        stamp: work array, the search that last touched each cell.
        heap: work array, the binary heap of open cells.
        pos: work array, each open cell's slot in ``heap``.
        gen: this search's stamp (even, larger than every earlier one).

    Returns:
        Flat indices (K,) of the path cells from start to goal; empty when unreachable.
    """
    closed = gen + 1
    g[start] = 0.0
    hh[start] = _octile(start, goal, w2)
    hf[start] = hh[start]
    parent[start] = -1
    stamp[start] = gen
    heap[0] = start
    pos[start] = 0
    n = 1
    dirs = np.empty(8, dtype=np.int64)
    while n > 0:
        cur = _pop(heap, pos, hf, hh, n)
        n -= 1
        stamp[cur] = closed
        if cur == goal:
            return _unroll(parent, start, goal, w2)
        gc = g[cur]
        for t in range(_successor_dirs(pad, cur, parent[cur], w2, dirs)):
            jp = _jump(pad, cur, dirs[t], w2, goal)
            if jp < 0 or stamp[jp] == closed:
                continue
            cand = gc + _octile(cur, jp, w2)  # a straight or diagonal segment
            if stamp[jp] < gen:  # first seen in this search
                g[jp] = cand
                parent[jp] = cur
                hh[jp] = _octile(jp, goal, w2)
                hf[jp] = cand + hh[jp]
                stamp[jp] = gen
                _sift_up(heap, pos, hf, hh, jp, n)
                n += 1
            elif cand < g[jp]:  # open: decrease key
                g[jp] = cand
                parent[jp] = cur
                hf[jp] = cand + hh[jp]
                _sift_up(heap, pos, hf, hh, jp, pos[jp])
    return np.empty(0, dtype=np.int64)


class _Workspace:
    """Work arrays of the kernel, grown on demand and shared by every query.

    The kernel holds the GIL (no ``nogil``), so calls from several threads never overlap.
    """

    def __init__(self) -> None:
        self.capacity = 0
        self.gen = 0

    def arrays(self, n_cells: int) -> tuple:
        """The work arrays for ``n_cells`` cells and this search's stamp."""
        if n_cells > self.capacity or self.gen > 2**62:
            self.capacity = max(n_cells, self.capacity)
            c = self.capacity
            self.g, self.hf, self.hh = np.empty(c), np.empty(c), np.empty(c)
            self.parent = np.empty(c, dtype=np.int64)
            self.stamp = np.zeros(c, dtype=np.int64)
            self.heap = np.empty(c, dtype=np.int64)
            self.pos = np.empty(c, dtype=np.int64)
            self.gen = 0
        self.gen += 2
        return (self.g, self.hf, self.hh, self.parent, self.stamp, self.heap, self.pos, self.gen)


_WORKSPACE = _Workspace()


def shortest_path(free, start, goal) -> tuple[np.ndarray | None, float]:
    """Exact 8-connected shortest path on a free grid (numba JPS A*, MovingAI rules).

    Args:
        free: bool array (H, W), True = free (0/1 integer or float arrays are accepted).
        start: (row, col) of the start cell.
        goal: (row, col) of the goal cell.

    Returns:
        ``(path, length)``: path is an int array (K, 2) of (row, col) from start to goal
        inclusive, every step to one of the 8 neighbours, and length its cost [cells]
        (straight 1, diagonal sqrt(2)); ``(None, inf)`` when the goal is unreachable or
        start/goal is blocked or out of bounds. ``start == goal`` gives
        ``([[start]], 0.0)``.

    Raises:
        ValueError: naming ``free``, ``start`` or ``goal`` on malformed input.
    """
    free, s, t, answer = prepare_query(free, start, goal)
    if answer is not None:
        return answer
    h, w = free.shape
    w2 = w + 2
    pad = np.zeros((h + 2, w2), dtype=bool)
    pad[1:-1, 1:-1] = free
    flat = jps_kernel(
        pad.ravel(),
        w2,
        (s[0] + 1) * w2 + s[1] + 1,
        (t[0] + 1) * w2 + t[1] + 1,
        *_WORKSPACE.arrays(pad.size),
    )
    if flat.size == 0:
        return None, math.inf
    rows, cols = np.divmod(flat, w2)
    path = np.stack([rows - 1, cols - 1], axis=1)
    return path, path_length(path)
