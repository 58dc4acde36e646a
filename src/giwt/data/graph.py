"""One sample: the star graph of a deciding robot and its communicating teammates.

See docs/design.md#expert-datasets.

Node 0 is the deciding robot, the others its neighbours in ascending robot index. Every
node carries its local map in the deciding robot's goal frame; edges run j -> 0 with the
distance [m], the bearing [rad] and, per node, the 7 x 7 cell index (node 0 is 24) of a
grid over [-r_com, r_com]^2 (docs/design.md#communication-graph): every neighbour lies within
r_com, so the grid spans where a teammate can be, also when r_com differs from r_fov.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from omegaconf import DictConfig
from torch_geometric.data import Data

from giwt.sensing import cell_index, local_maps


def goal_frame(pos: np.ndarray, goal: np.ndarray) -> float:
    """Heading [rad] of the goal frame: +x from ``pos`` toward ``goal``, +y to its left."""
    return math.atan2(float(goal[1] - pos[1]), float(goal[0] - pos[0]))


def build_graph(
    i: int,
    positions: np.ndarray,
    goal_xy: np.ndarray,
    scans: np.ndarray,
    yaws: np.ndarray,
    adjacency: np.ndarray,
    cfg: DictConfig,
) -> Data:
    """Build the model input of robot ``i`` from everyone's scans, live or offline.

    Args:
        i: index of the deciding robot.
        positions: (N, 2) robot positions [m].
        goal_xy: (2,) the deciding robot's goal [m].
        scans: (N, beams) ranges [m] (+inf = no return), beam k at yaw - pi + 2 pi k / beams.
        yaws: (N,) headings [rad] at which the scans were taken.
        adjacency: (N, N) bool communication graph (docs/design.md#communication-graph).
        cfg: composed config (``sensor``: the local maps; ``comm.r_com``: the cell grid).
    """
    s = cfg.sensor
    positions = np.asarray(positions, dtype=np.float64)
    neighbours = np.flatnonzero(adjacency[i])
    neighbours = neighbours[neighbours != i]
    nodes = np.concatenate([[i], neighbours]).astype(np.int64)
    frame = goal_frame(positions[i], np.asarray(goal_xy, dtype=np.float64))
    maps = local_maps(
        np.asarray(scans)[nodes],
        np.asarray(yaws)[nodes],
        frame,
        s.r_fov,
        s.map_size,
        s.map_resolution,
    )
    c, sn = math.cos(frame), math.sin(frame)
    d = positions[neighbours] - positions[i]
    rel = np.stack([c * d[:, 0] + sn * d[:, 1], -sn * d[:, 0] + c * d[:, 1]], axis=1)
    cells = np.concatenate([[24], cell_index(rel, float(cfg.comm.r_com))]).astype(np.int64)
    n = len(neighbours)
    return Data(
        x=torch.from_numpy(np.ascontiguousarray(maps, dtype=np.uint8)),
        edge_index=torch.stack([torch.arange(1, n + 1), torch.zeros(n, dtype=torch.long)]),
        dist=torch.from_numpy(np.hypot(rel[:, 0], rel[:, 1]).astype(np.float32)),
        bearing=torch.from_numpy(np.arctan2(rel[:, 1], rel[:, 0]).astype(np.float32)),
        cell=torch.from_numpy(cells),
        robot_ids=torch.from_numpy(nodes),
        num_nodes=n + 1,
    )
