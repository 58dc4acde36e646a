"""The plumbing check's data: every graph given a synthetic teammate whose map carries the
label, so that a model which reads its neighbours' maps can reach near-perfect accuracy.

See docs/design.md#plumbing-check.

The teammate is appended after each graph's last neighbour (:func:`with_label_neighbour`).
Its map is blank but for the mark, a filled square of occupied cells centred in the map's
left half (rows above the centre row, +y of the goal frame) when the label is left and in
its right half when it is right (:func:`label_mark`). It sits at a point drawn uniformly in
a cell drawn uniformly among the cells of the 7 x 7 grid that a teammate within r_com can
occupy, node 0's own cell left out (:func:`draw_positions`); its cell, distance and bearing
agree as :func:`giwt.data.build_graph` would store them. Its robot index is one above the
store's largest. The original nodes and edges are kept byte for byte.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping, Sequence

import numpy as np

from giwt.config.base import GRID_CELLS
from giwt.config.digest import reads
from giwt.data.nodes import append_neighbour
from giwt.data.store import GraphStore
from giwt.sensing import cell_index

log = logging.getLogger(__name__)

#: Node 0's cell, the centre of the grid: never given to the synthetic teammate.
CENTRE_CELL = GRID_CELLS**2 // 2
#: The splits the check rewrites, in the order their generators are seeded.
SPLITS = ("train", "test", "val")
#: Labels (docs/design.md#expert-label): 0 = left, 1 = right.
LEFT = 0


def reachable_cells(r_com: float) -> np.ndarray:
    """The cells of the 7 x 7 grid over [-r_com, r_com]^2 that hold a point within r_com
    [m] of the centre, less node 0's (:data:`CENTRE_CELL`): the grid's four corner cells lie
    wholly beyond r_com.
    """
    width = 2.0 * r_com / GRID_CELLS
    lo = -r_com + width * np.arange(GRID_CELLS)
    near = np.where(lo > 0, lo, np.where(lo + width < 0, -(lo + width), 0.0))  # per axis
    rows, cols = np.meshgrid(near, near, indexing="ij")
    cells = np.flatnonzero(np.hypot(rows, cols).ravel() < r_com)
    return cells[cells != CENTRE_CELL]


def draw_positions(
    rng: np.random.Generator, n: int, r_com: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` teammate positions: a cell uniform over :func:`reachable_cells`, then a point
    uniform over the part of that cell within r_com [m], by rejection.

    A point is kept only if the cell of its stored (float32) distance and bearing, read
    back as :func:`giwt.sensing.cell_index` reads a position, is the drawn cell, so cell,
    distance and bearing always agree.

    Returns:
        (n,) int8 cells, float32 distances [m] and float32 bearings [rad].
    """
    cells = reachable_cells(r_com)
    cell = rng.choice(cells, size=n).astype(np.int64)
    width = 2.0 * r_com / GRID_CELLS
    x0 = -r_com + width * (cell % GRID_CELLS)
    y0 = -r_com + width * (cell // GRID_CELLS)
    dist, bearing = np.zeros(n, np.float32), np.zeros(n, np.float32)
    pending = np.arange(n)
    while len(pending):
        x = x0[pending] + width * rng.random(len(pending))
        y = y0[pending] + width * rng.random(len(pending))
        d, b = np.hypot(x, y).astype(np.float32), np.arctan2(y, x).astype(np.float32)
        back = np.stack([d * np.cos(b.astype(np.float64)), d * np.sin(b.astype(np.float64))], -1)
        ok = (d <= r_com) & (cell_index(back, r_com) == cell[pending])
        dist[pending[ok]], bearing[pending[ok]] = d[ok], b[ok]
        pending = pending[~ok]
    return cell.astype(np.int8), dist, bearing


def label_mark(labels: np.ndarray, map_size: int, mark: int, channels: int = 2) -> np.ndarray:
    """Blank local maps, one per label, each with a ``mark`` x ``mark`` square of occupied
    cells (channel 0) centred in the half of the map on the side of the turn: rows above
    the centre row (+y, left) for a left label, below it for a right one; columns centred.

    Raises:
        ValueError: a mark that does not fit in half a map (1 <= mark <= (S - 1) // 2).
    """
    half, room = map_size // 2, (map_size - 1) // 2
    if not 1 <= mark <= room:
        raise ValueError(f"label_mark: mark={mark} cells does not fit half a {map_size}-cell map")
    labels = np.asarray(labels, dtype=np.int64)
    out = np.zeros((len(labels), channels, map_size, map_size), dtype=np.uint8)
    offset = 1 + (room - mark) // 2  # from the centre row to the square's near edge
    cols = slice(half - mark // 2, half - mark // 2 + mark)
    left = slice(half + offset, half + offset + mark)
    right = slice(half - offset - mark + 1, half - offset + 1)
    out[labels == LEFT, 0, left, cols] = 1
    out[labels != LEFT, 0, right, cols] = 1
    return out


def with_label_neighbour(store: GraphStore, rng_seed: int | Sequence[int], mark: int) -> GraphStore:
    """``store`` with one synthetic teammate per graph whose map carries the graph's label.

    Deterministic for a given ``rng_seed`` (``np.random.default_rng``); ``store`` is not
    changed and every original node and edge is kept byte for byte.

    Args:
        store: a split's graphs; its ``r_com`` attribute sets the cell grid.
        rng_seed: seed of the positions' generator.
        mark: side of the label's square [cells] (:func:`label_mark`).

    Raises:
        ValueError: a store without ``r_com``, or a mark that does not fit.
    """
    store.finalize()
    if "r_com" not in store.attrs:
        raise ValueError("with_label_neighbour: the store records no r_com (the cell grid)")
    labels = np.asarray(store.meta["y"], dtype=np.int64)
    maps = label_mark(labels, store.maps.shape[-1], mark, store.maps.shape[1])
    cell, dist, bearing = draw_positions(
        np.random.default_rng(rng_seed), len(labels), float(store.attrs["r_com"])
    )
    new_id = int(store.robot_ids.max()) + 1 if len(store.robot_ids) else 0
    robot = np.full(len(labels), new_id, dtype=store.robot_ids.dtype)
    return append_neighbour(store, maps, cell, robot, dist, bearing)


@reads("fusion.plumbing.mark", "seed")
def write_label_splits(
    sources: Mapping[str, str | os.PathLike],
    outputs: Mapping[str, str | os.PathLike],
    mark: int,
    seed: int = 0,
) -> dict[str, dict]:
    """Write each split of :data:`SPLITS` with its label teammate (:func:`with_label_neighbour`,
    split k seeded with ``(seed, k)``); returns each written split's label balance.

    Raises:
        ValueError: ``sources`` or ``outputs`` not naming exactly the three splits.
    """
    for what, given in (("sources", sources), ("outputs", outputs)):
        if set(given) != set(SPLITS):
            raise ValueError(f"write_label_splits: {what} name {sorted(given)}, not {SPLITS}")
    out = {}
    for k, split in enumerate(SPLITS):
        augmented = with_label_neighbour(GraphStore.load(sources[split]), (int(seed), k), mark)
        augmented.save(outputs[split])
        out[split] = augmented.label_balance()
        log.info("plumbing %s: %s -> %s %s", split, sources[split], outputs[split], out[split])
    return out
