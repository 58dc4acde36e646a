"""Input checks and path helpers shared by both shortest-path implementations.

See docs/design.md#key-points-and-labels.

Both :func:`giwt.expert.shortest_path` (numba) and
:func:`giwt.expert.shortest_path_reference` (plain Python) follow the MovingAI grid
rules: 8-connected moves, straight steps cost 1, diagonal steps sqrt(2), and a diagonal
step only when both orthogonal cells it passes between are free (no corner cutting).

Source: N. Sturtevant, "Benchmarks for Grid-Based Pathfinding", IEEE TCIAIG 4(2), 2012,
https://movingai.com/benchmarks/grids.html
"""

from __future__ import annotations

import math

import numpy as np

SQRT2 = math.sqrt(2.0)


def check_free(free) -> np.ndarray:
    """Return ``free`` as a C-contiguous bool array (H, W), or raise ``ValueError``.

    Args:
        free: 2-D array, True = free. Bool, or integer/float holding only 0 and 1.

    Raises:
        ValueError: naming ``free`` when it is not 2-D or cannot be read as bool.
    """
    try:
        arr = np.asarray(free)
    except Exception as err:  # ragged nested lists and the like
        raise ValueError(f"free: cannot be read as an array ({err})") from None
    if arr.ndim != 2:
        raise ValueError(f"free: must be a 2-D grid (H, W), got shape {arr.shape}")
    if arr.dtype == np.bool_:
        return np.ascontiguousarray(arr)
    if arr.dtype.kind in "iuf":
        if arr.size and not np.all((arr == 0) | (arr == 1)):
            raise ValueError(f"free: {arr.dtype} grid must hold only 0 and 1 to be read as bool")
        return np.ascontiguousarray(arr.astype(bool))
    raise ValueError(f"free: dtype {arr.dtype} cannot be read as bool (True = free)")


def check_cell(cell, name: str) -> tuple[int, int]:
    """Return ``cell`` as an integer (row, col) pair, or raise ``ValueError`` naming it.

    Args:
        cell: a length-2 sequence of integer-valued numbers (row, col).
        name: the argument's name for the error message ("start" or "goal").
    """
    try:
        arr = np.asarray(cell)
    except Exception as err:
        raise ValueError(f"{name}: cannot be read as (row, col) ({err})") from None
    if arr.shape != (2,):
        raise ValueError(f"{name}: must be a (row, col) pair of length 2, got {cell!r}")
    if arr.dtype.kind not in "iuf" or (
        arr.dtype.kind == "f" and not np.all(np.isfinite(arr) & (arr == np.round(arr)))
    ):
        raise ValueError(f"{name}: must hold two integers (row, col), got {cell!r}")
    return int(arr[0]), int(arr[1])


def is_open(free: np.ndarray, cell: tuple[int, int]) -> bool:
    """True when ``cell`` lies inside the grid and is free."""
    i, j = cell
    return 0 <= i < free.shape[0] and 0 <= j < free.shape[1] and bool(free[i, j])


def path_length(path: np.ndarray) -> float:
    """Length [cells] of an 8-connected path: straight steps count 1, diagonal sqrt(2).

    The length is computed from the step counts (n_straight + n_diagonal sqrt(2)), so
    equal paths always give the same float whatever order they were summed in.
    """
    steps = np.abs(np.diff(np.asarray(path, dtype=np.int64), axis=0))
    n_diag = int(np.count_nonzero((steps[:, 0] == 1) & (steps[:, 1] == 1)))
    return float((len(steps) - n_diag) + n_diag * SQRT2)


def prepare_query(free, start, goal):
    """Validate a query; returns (free, start, goal, answer) where ``answer`` is the
    result of a trivial query (blocked or out-of-bounds end: ``(None, inf)``; start ==
    goal: ``([start], 0.0)``) and None when a search is needed.
    """
    free = check_free(free)
    s = check_cell(start, "start")
    t = check_cell(goal, "goal")
    if not (is_open(free, s) and is_open(free, t)):
        return free, s, t, (None, math.inf)
    if s == t:
        return free, s, t, (np.array([s], dtype=np.int64), 0.0)
    return free, s, t, None
