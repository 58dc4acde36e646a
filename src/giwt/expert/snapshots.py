"""Robot redraws of one map with every robot's scan (docs/design.md#robot-redraws).

The expert data label the key points of these snapshots, and the fusion oracle
(docs/design.md#fusion-oracle) re-reads the same snapshots to plan on the map the scans
reveal; both draw them here, so the two cannot drift. Snapshot ``k`` of a map draws its
robots from ``default_rng([scene.seed, k, 4])`` and scans them with
``expert.lidar_backend``, each robot facing its goal.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import NamedTuple

import numpy as np
from omegaconf import DictConfig

from giwt.world import Scene, SceneParams
from giwt.world.generate import free_components, redraw_robots


class Snapshot(NamedTuple):
    """One robot redraw of a map and what every robot scans there.

    Attributes:
        index: the snapshot's index on its map.
        scene: the map with the redrawn robots.
        pos: (N, 2) robot positions [m].
        goals: (N, 2) robot goals [m].
        yaws: (N,) headings [rad], each robot facing its goal.
        scans: (N, beams) ranges [m], +inf for no return.
    """

    index: int
    scene: Scene
    pos: np.ndarray
    goals: np.ndarray
    yaws: np.ndarray
    scans: np.ndarray


def scene_snapshots(
    scene: Scene,
    cfg: DictConfig,
    free: np.ndarray,
    geometry: tuple[np.ndarray, np.ndarray],
    indices: Iterable[int] | None = None,
) -> Iterator[Snapshot]:
    """Yield the robot redraws of one map with all robots' scans, skipping empty ones.

    Args:
        scene: the map (its robots are ignored).
        cfg: config for ``world``, ``robot``, ``task``, ``sensor`` (beams, r_fov, height)
            and ``expert.lidar_backend``; ``data.snapshots_per_scene`` when ``indices``
            is None.
        free: the map's free grid inflated by r_protect (``~occupancy_grid``).
        geometry: the map's caster geometry, walls included (``scene.geometry``).
        indices: the snapshot indices to draw; by default all of
            ``range(data.snapshots_per_scene)``. Each is drawn from its own generator,
            so any subset gives the same snapshots.
    """
    from giwt.sensing import make_lidar

    p = SceneParams.from_cfg(cfg)
    components = free_components(free)
    s = cfg.sensor
    lidar = make_lidar(
        geometry, backend=cfg.expert.lidar_backend, beams=s.beams, r_fov=s.r_fov, height=s.height
    )
    if indices is None:
        indices = range(cfg.data.snapshots_per_scene)
    try:
        for snap_index in indices:
            rng = np.random.default_rng([scene.seed, snap_index, 4])  # robot redraw
            snap = redraw_robots(scene, rng, p, components)
            if not snap.robots:
                continue
            pos = np.array([r.start for r in snap.robots])
            goals = np.array([r.goal for r in snap.robots])
            yaws = np.array([r.yaw for r in snap.robots])  # each robot faces its goal
            scans = lidar.scan_many(np.column_stack([pos, yaws]))
            yield Snapshot(int(snap_index), snap, pos, goals, yaws, scans)
    finally:
        lidar.close()
