"""Synthetic star graphs in the data stage's sample format, for the model tests, the
demo of ``python -m giwt.models`` and the training benchmark (``python -m giwt.bench train``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
from torch_geometric.data import Data


def grid_cell(dx: float, dy: float, r_fov: float, cells: int = 7) -> int:
    """Index (row-major, row = y) of the cell of a ``cells x cells`` grid over
    ``[-r_fov, r_fov]^2`` holding the offset (dx, dy) [m]; the centre is ``cells**2 // 2``.
    """
    size = 2.0 * r_fov / cells
    col = min(max(int(math.floor((dx + r_fov) / size)), 0), cells - 1)
    row = min(max(int(math.floor((dy + r_fov) / size)), 0), cells - 1)
    return row * cells + col


def star_graph(
    maps: np.ndarray | torch.Tensor,
    offsets: Sequence[Sequence[float]],
    r_fov: float,
    y: int,
) -> Data:
    """One sample: node 0 the deciding robot, node j >= 1 a neighbour at ``offsets[j-1]``.

    Args:
        maps: local maps ``(nodes, C, S, S)`` of 0/1 values (stored as uint8).
        offsets: the (dx, dy) [m] of each neighbour in the goal frame.
        r_fov: perception radius [m] of the 7 x 7 cell grid.
        y: label, 0 = left, 1 = right.
    """
    maps = torch.as_tensor(np.asarray(maps), dtype=torch.uint8)
    n_nb = maps.shape[0] - 1
    if len(offsets) != n_nb:
        raise ValueError(f"{maps.shape[0]} maps need {n_nb} neighbour offsets, got {len(offsets)}")
    off = np.asarray(offsets, dtype=np.float64).reshape(n_nb, 2)
    cells = [grid_cell(0.0, 0.0, r_fov)] + [grid_cell(dx, dy, r_fov) for dx, dy in off]
    return Data(
        x=maps,
        edge_index=torch.stack([torch.arange(1, n_nb + 1), torch.zeros(n_nb, dtype=torch.long)]),
        dist=torch.as_tensor(np.hypot(off[:, 0], off[:, 1]), dtype=torch.float32),  # [m]
        bearing=torch.as_tensor(np.arctan2(off[:, 1], off[:, 0]), dtype=torch.float32),  # [rad]
        cell=torch.as_tensor(cells, dtype=torch.long),
        y=torch.tensor([int(y)]),
    )


def random_graph(
    rng: np.random.Generator,
    nodes: int,
    map_size: int,
    r_fov: float,
    in_channels: int = 2,
) -> Data:
    """A star graph of random 0/1 maps, neighbours uniform in the disc of radius r_fov."""
    maps = rng.random((nodes, in_channels, map_size, map_size)) < 0.3
    radius = r_fov * np.sqrt(rng.uniform(0.01, 1.0, nodes - 1))  # [m]
    angle = rng.uniform(-np.pi, np.pi, nodes - 1)  # [rad]
    offsets = np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)
    return star_graph(maps, offsets, r_fov, int(rng.integers(2)))
