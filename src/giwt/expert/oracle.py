"""The fusion oracle: the expert's A* turn on the map known from scans.

See docs/design.md#fusion-oracle.

How much is there to fuse? For each test graph the snapshot it came from is drawn again
(:func:`giwt.expert.snapshots.scene_snapshots`), the scans of a set of robots are
rasterised into the world grid (``world.resolution``) and the expert's turn
(:func:`giwt.expert.expert_label`: the same snapping, A*, taut path and read-out) is
planned on that known map instead of the full one. Three sets, each a superset of the
one before: node 0's own scan, node 0 and its graph neighbours (the store's
``robot_ids``, so whatever ``comm.r_com`` built the store), and the whole team of the
snapshot.

Known map: a beam's cells up to its hit are free and the hit cell occupied (a no-return
beam is free up to r_fov), sampled as the local maps are (:mod:`giwt.sensing.localmap`);
a cell that any scan saw hit is occupied. Occupied cells are inflated by
``robot.r_protect``: a cell is blocked when its centre lies closer than r_protect to the
centre of an occupied cell, as the expert blocks cells closer than r_protect to an
obstacle. The boundary walls, and so their r_protect band, are known to every robot.
Cells no scan saw are read by ``fusion.oracle.unknown``: ``free`` (the planner's
free-space assumption) or ``occupied`` (blocked, not inflated). A goal that cannot be
reached on the known map gets :data:`UNREACHABLE`.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from omegaconf import DictConfig
from tqdm import tqdm

from giwt.config.base import FUSION_UNKNOWN
from giwt.expert.label import expert_label
from giwt.expert.snapshots import Snapshot, scene_snapshots
from giwt.sensing import beam_offsets
from giwt.world import Scene, occupancy_grid
from giwt.world.scene import scene_path

log = logging.getLogger(__name__)

#: The robot sets whose scans make a known map, each a superset of the one before.
SOURCES = ("own", "neighbours", "team")
#: The turn code of a goal that cannot be reached on the known map (labels are 0 = left,
#: 1 = right, as the store's ``y``).
UNREACHABLE = -1
#: The store attributes that the reconstructed scans must share with the config.
_SENSOR_ATTRS = ("r_fov", "beams")


class KnownMap(NamedTuple):
    """Cells seen by scans, per robot (N, H, W) or fused (H, W).

    Attributes:
        free: cells a beam crossed before its hit (or up to r_fov), not hit by any beam.
        occupied: cells holding a beam's hit point.
    """

    free: np.ndarray
    occupied: np.ndarray

    def fuse(self, robots: Sequence[int]) -> KnownMap:
        """The (H, W) map of the given robots' scans: hit in any scan is occupied."""
        rows = np.asarray(robots, dtype=np.int64)
        occupied = self.occupied[rows].any(axis=0)
        return KnownMap(self.free[rows].any(axis=0) & ~occupied, occupied)


def scan_cells(
    scans: np.ndarray, poses: np.ndarray, shape: tuple[int, int], resolution: float, r_fov: float
) -> KnownMap:
    """Rasterise each robot's scan into the world grid (docs/design.md#fusion-oracle).

    Cell (i, j) covers x in [j res, (j+1) res) and y in [i res, (i+1) res), as the
    occupancy grid. Each beam is sampled as the local maps are, at steps of at most
    res / 2 from the robot: up to its hit (the hit cell occupied, not free), or up to
    r_fov inclusive without a return. NaN and negative ranges are skipped, finite ranges
    beyond r_fov count as no return, and points outside the grid are dropped.

    Args:
        scans: (N, beams) ranges [m], +inf for no return.
        poses: (N, 3) x [m], y [m] and heading [rad] at which each scan was taken (beam
            k at heading - pi + 2 pi k / beams).
        shape: the grid (H, W).
        resolution: cell size [m] (``world.resolution``).
        r_fov: sensing range [m].

    Returns:
        A :class:`KnownMap` of (N, H, W) bool arrays, one layer per robot.
    """
    ranges = np.asarray(scans, dtype=np.float64)
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    if ranges.ndim != 2 or ranges.shape[0] != poses.shape[0]:
        raise ValueError(f"scans {ranges.shape} and poses {poses.shape}: need (N, beams), (N, 3)")
    n, beams = ranges.shape
    h, w = shape
    phi = poses[:, 2:3] + beam_offsets(beams)[None, :]  # (N, B) [rad]
    cos, sin = np.cos(phi), np.sin(phi)
    with np.errstate(invalid="ignore"):
        hit = ranges <= r_fov  # False for inf and NaN
        valid = ~np.isnan(ranges) & (np.where(hit, ranges, r_fov) >= 0.0)
    end = np.where(hit, ranges, r_fov)
    end = np.where(valid, end, 0.0)
    steps = np.ceil(end / (0.5 * resolution)).astype(np.int64)
    step = np.divide(end, steps, out=np.zeros_like(end), where=steps > 0)
    last = np.where(hit, steps, steps + 1)  # samples per beam
    j = np.arange(int(last.max(initial=0)))
    t = step[..., None] * j  # (N, B, S) [m]
    keep = (j < last[..., None]) & valid[..., None]
    free = _mark(
        np.zeros((n, h, w), dtype=bool),
        np.broadcast_to(np.arange(n)[:, None, None], t.shape)[keep],
        poses[:, 0:1, None] + t * cos[..., None],
        poses[:, 1:2, None] + t * sin[..., None],
        keep,
        resolution,
    )
    keep = hit & valid
    occupied = _mark(
        np.zeros((n, h, w), dtype=bool),
        np.broadcast_to(np.arange(n)[:, None], ranges.shape)[keep],
        poses[:, 0:1] + np.where(keep, ranges, 0.0) * cos,
        poses[:, 1:2] + np.where(keep, ranges, 0.0) * sin,
        keep,
        resolution,
    )
    return KnownMap(free & ~occupied, occupied)


def _mark(grid, layer, x, y, keep, resolution):
    """Set the cells of the kept points (x, y) [m] in their layers, dropping outside ones."""
    rows = np.floor(y[keep] / resolution).astype(np.int64)
    cols = np.floor(x[keep] / resolution).astype(np.int64)
    inside = (rows >= 0) & (rows < grid.shape[1]) & (cols >= 0) & (cols < grid.shape[2])
    grid[layer[inside], rows[inside], cols[inside]] = True
    return grid


def inflate(occupied: np.ndarray, r_protect: float, resolution: float) -> np.ndarray:
    """Cells whose centre lies closer than ``r_protect`` [m] to an occupied cell's centre.

    Args:
        occupied: (H, W) bool grid.
        r_protect: inflation radius [m] (``robot.r_protect``).
        resolution: cell size [m].
    """
    out = occupied.copy()
    rows, cols = np.nonzero(occupied)
    k = int(math.ceil(r_protect / resolution))
    h, w = occupied.shape
    for di in range(-k, k + 1):
        for dj in range(-k, k + 1):
            if (di or dj) and math.hypot(di, dj) * resolution < r_protect:
                r, c = rows + di, cols + dj
                inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
                out[r[inside], c[inside]] = True
    return out


def boundary_band(scene: Scene, cfg: DictConfig) -> np.ndarray:
    """The cells within r_protect of the boundary walls (H, W), known to every robot."""
    walls_only = dataclasses.replace(scene, obstacles=[], robots=[])
    return occupancy_grid(walls_only, float(cfg.world.resolution), float(cfg.robot.r_protect))


def planning_free(known: KnownMap, boundary: np.ndarray, cfg: DictConfig) -> np.ndarray:
    """The free grid (H, W) that the oracle plans on from a fused known map.

    Args:
        known: an (H, W) :class:`KnownMap`.
        boundary: the walls' band (:func:`boundary_band`), always blocked.
        cfg: config for ``world.resolution``, ``robot.r_protect`` and
            ``fusion.oracle.unknown`` (``free``: unseen cells are free; ``occupied``:
            they are blocked, not inflated).

    Raises:
        ValueError: ``fusion.oracle.unknown`` outside :data:`FUSION_UNKNOWN`.
    """
    unknown = str(cfg.fusion.oracle.unknown)
    if unknown not in FUSION_UNKNOWN:
        raise ValueError(f"fusion.oracle.unknown={unknown!r}: must be one of {FUSION_UNKNOWN}")
    blocked = inflate(known.occupied, float(cfg.robot.r_protect), float(cfg.world.resolution))
    blocked |= boundary
    if unknown == "occupied":
        blocked |= ~(known.free | known.occupied)
    return ~blocked


def known_turn(scene: Scene, free: np.ndarray, start, goal, cfg: DictConfig) -> int:
    """The expert's turn on a free grid in the store's coding: 0 left, 1 right, -1 unreachable.

    Args:
        scene: the map (its grid shape).
        free: the (H, W) free grid to plan on.
        start: robot position (x, y) [m].
        goal: its goal (x, y) [m].
        cfg: config as for :func:`giwt.expert.expert_label`.
    """
    label = expert_label(scene, start, goal, free=free, cfg=cfg).label
    return UNREACHABLE if label == 0 else (0 if label > 0 else 1)


class SnapshotOracle:
    """The known maps of one snapshot, on which any of its robots' turns are planned.

    Args:
        snap: a :class:`giwt.expert.snapshots.Snapshot`.
        cfg: config for ``world``, ``robot``, ``sensor.r_fov``, ``expert`` and
            ``fusion.oracle.unknown``.
        boundary: the walls' band of the map (:func:`boundary_band`), computed when None.
    """

    def __init__(self, snap: Snapshot, cfg: DictConfig, boundary: np.ndarray | None = None):
        self.snap = snap
        self.cfg = cfg
        self.boundary = boundary_band(snap.scene, cfg) if boundary is None else boundary
        res = float(cfg.world.resolution)
        shape = (int(round(snap.scene.size[1] / res)), int(round(snap.scene.size[0] / res)))
        poses = np.column_stack([snap.pos, snap.yaws])
        self.known = scan_cells(snap.scans, poses, shape, res, float(cfg.sensor.r_fov))
        self._team: np.ndarray | None = None

    def free(self, robots: Sequence[int]) -> np.ndarray:
        """The planning grid (H, W) of the given robots' fused scans."""
        return planning_free(self.known.fuse(robots), self.boundary, self.cfg)

    def turns(self, nodes: Sequence[int]) -> dict[str, int]:
        """The turns of robot ``nodes[0]`` from its own scan, with its graph neighbours
        ``nodes[1:]``, and with the whole team, keyed by :data:`SOURCES`.
        """
        if self._team is None:
            self._team = self.free(range(len(self.snap.pos)))
        i = int(nodes[0])
        own = self.free([i])
        fused = self.free(nodes) if len(nodes) > 1 else own
        start, goal = self.snap.pos[i], self.snap.goals[i]
        return {
            name: known_turn(self.snap.scene, grid, start, goal, self.cfg)
            for name, grid in zip(SOURCES, (own, fused, self._team), strict=True)
        }


def known_map_turns(cfg: DictConfig, scenes_dir: str | os.PathLike, store) -> dict[str, np.ndarray]:
    """The oracle's turn of every graph of a store from own, neighbours' and team scans.

    Each graph's snapshot is drawn again as the expert data drew it, and the position,
    goal and map seed of its node 0 must match the store's.

    Args:
        cfg: the config the store was built with (``world``, ``robot``, ``task``,
            ``sensor``, ``expert``) and ``fusion.oracle.unknown``; ``comm`` is not read,
            the neighbours are the store's.
        scenes_dir: the dataset's scene directory (``scene_00000.json`` onwards).
        store: a :class:`giwt.data.store.GraphStore` (e.g. a test split).

    Returns:
        ``own``, ``neighbours`` and ``team``: (G,) int64 turns, 0 left, 1 right,
        :data:`UNREACHABLE` where the goal cannot be reached on that known map.

    Raises:
        ValueError: the store's sensor differs from the config, or a graph does not
            match its reconstructed snapshot (naming the scene file and the graph).
    """
    store.finalize()
    for key in _SENSOR_ATTRS:
        if key in store.attrs and float(store.attrs[key]) != float(cfg.sensor[key]):
            raise ValueError(
                f"store built with {key}={store.attrs[key]}, config has sensor.{key}="
                f"{cfg.sensor[key]}: pass the config the store was built with"
            )
    meta, ptr = store.meta, np.asarray(store.node_ptr)
    out = {k: np.full(len(store), UNREACHABLE, dtype=np.int64) for k in SOURCES}
    res, r_protect = float(cfg.world.resolution), float(cfg.robot.r_protect)
    bar = tqdm(total=len(store), desc="oracle", mininterval=2)
    for k in np.unique(meta["scene_index"]):
        path = scene_path(scenes_dir, int(k))
        scene = Scene.load(path)
        graphs = np.flatnonzero(meta["scene_index"] == k)
        bad = graphs[meta["scene_seed"][graphs] != scene.seed]
        if bad.size:
            raise ValueError(
                f"{path}: graph {int(bad[0])} has map seed {int(meta['scene_seed'][bad[0]])}, "
                f"the scene file {scene.seed}: the store was not built from these scenes"
            )
        free = ~occupancy_grid(scene, res, r_protect)
        geometry = scene.geometry(wall_thickness=float(cfg.world.wall_thickness))
        boundary = boundary_band(scene, cfg)
        snaps = sorted({int(s) for s in meta["snapshot"][graphs]})
        seen = set()
        for snap in scene_snapshots(scene, cfg, free, geometry, snaps):
            seen.add(snap.index)
            oracle = SnapshotOracle(snap, cfg, boundary)
            for g in graphs[meta["snapshot"][graphs] == snap.index]:
                nodes = np.asarray(store.robot_ids[ptr[g] : ptr[g + 1]], dtype=np.int64)
                _check_graph(path, int(g), snap, meta, nodes)
                for name, turn in oracle.turns(nodes).items():
                    out[name][g] = turn
                bar.update(1)
        missing = sorted(set(snaps) - seen)
        if missing:
            raise ValueError(
                f"{path}: snapshot {missing[0]} has no robots, but graphs of the store "
                "come from it: the store was not built with this config"
            )
    bar.close()
    log.info(
        "oracle on %d graphs: %s unreachable",
        len(store),
        {k: int((v == UNREACHABLE).sum()) for k, v in out.items()},
    )
    return out


def _check_graph(path, g: int, snap: Snapshot, meta: dict, nodes: np.ndarray) -> None:
    """Check graph ``g``'s nodes, and node 0's position and goal, against its snapshot."""
    i = int(meta["robot"][g])
    where = f"{path}: graph {g} (snapshot {snap.index}, robot {i})"
    n = len(snap.pos)
    if len(nodes) == 0 or int(nodes[0]) != i or (nodes < 0).any() or (nodes >= n).any():
        raise ValueError(f"{where}: node robots {nodes.tolist()} do not fit {n} robots")
    for key, value in (("pos", snap.pos[i]), ("goal", snap.goals[i])):
        stored = np.asarray(meta[key][g])
        if not np.array_equal(np.asarray(value, dtype=stored.dtype), stored):
            raise ValueError(
                f"{where}: node 0 is reconstructed with {key} {value.tolist()}, the store "
                f"has {stored.tolist()}: the store was not built with this config"
            )
