"""Planar lidar backends and the factory that picks one by name (docs/design.md#sensing).

Two backends give the same ranges: ``fast`` (:class:`FastLidar`, a numba 2D caster, for
the rollouts) and ``pybullet`` (:class:`BulletLidar`, ``rayTestBatch``, the reference for
expert data). :data:`BACKENDS` is the one registry of them: ``sensor.backend`` and
``expert.lidar_backend`` name a key of it, and :func:`make_lidar` looks the class up there.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from giwt.sensing.lidar.base import (
    OBSTACLE_HEIGHT,
    Lidar,
    as_circles,
    as_poses,
    beam_offsets,
    scene_geometry,
)
from giwt.sensing.lidar.bullet import BulletLidar
from giwt.sensing.lidar.fast import FastLidar

#: Backend name -> lidar class: the names ``sensor.backend`` may take.
BACKENDS: dict[str, type[Lidar]] = {"fast": FastLidar, "pybullet": BulletLidar}

__all__ = [
    "BACKENDS",
    "OBSTACLE_HEIGHT",
    "BulletLidar",
    "FastLidar",
    "Lidar",
    "as_circles",
    "as_poses",
    "beam_offsets",
    "lidar_from_cfg",
    "make_lidar",
    "scan_team",
    "scene_geometry",
]


def make_lidar(
    scene: Any,
    backend: str,
    beams: int,
    r_fov: float,
    height: float,
    *,
    wall_thickness: float | None = None,
) -> Lidar:
    """Build a lidar of a registered backend over a scene.

    Args:
        scene: a :class:`giwt.world.Scene` or a geometry tuple (boxes, circles).
        backend: a key of :data:`BACKENDS`: "fast" (numba caster) or "pybullet"
            (``rayTestBatch`` reference).
        beams: number of beams, >= 8.
        r_fov: maximum range [m], > 0.
        height: scan plane height [m], in (0, 1).
        wall_thickness: the walls' thickness [m] (``world.wall_thickness``), required
            with a Scene and refused with a tuple (:func:`scene_geometry`).

    Returns:
        A :class:`Lidar`; call ``close()`` when done (pybullet holds a client).

    Raises:
        ValueError: unknown backend, a bad beams / r_fov / height / wall_thickness, or a
            Scene without wall_thickness (the message names it).
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown lidar backend={backend!r}: choose one of {tuple(BACKENDS)}")
    if isinstance(beams, bool) or int(beams) != beams or beams < 8:
        raise ValueError(f"lidar beams={beams!r}: must be an integer >= 8")
    if not (math.isfinite(r_fov) and r_fov > 0):
        raise ValueError(f"lidar r_fov={r_fov!r}: must be a finite range > 0 [m]")
    if not (0 < height < OBSTACLE_HEIGHT):
        raise ValueError(f"lidar height={height!r}: must be in (0, {OBSTACLE_HEIGHT}) [m]")
    geometry = scene_geometry(scene, wall_thickness)
    return BACKENDS[backend](geometry, int(beams), float(r_fov), float(height))


def lidar_from_cfg(scene: Any, cfg: Any, backend: str | None = None) -> Lidar:
    """The lidar ``cfg.sensor`` describes over a scene (backend, beams, r_fov, height).

    A Scene's walls are ``cfg.world.wall_thickness`` thick.

    Args:
        scene: a :class:`giwt.world.Scene` or a geometry tuple (boxes, circles).
        cfg: a composed config.
        backend: another key of :data:`BACKENDS` instead of ``sensor.backend`` (the
            expert data read ``expert.lidar_backend``).
    """
    s = cfg.sensor
    walls = float(cfg.world.wall_thickness) if hasattr(scene, "geometry") else None
    return make_lidar(
        scene,
        s.backend if backend is None else backend,
        int(s.beams),
        float(s.r_fov),
        float(s.height),
        wall_thickness=walls,
    )


def scan_team(lidar: Lidar, poses: Any, radius: float, robots_in_scan: bool) -> np.ndarray:
    """Scans of a whole team, drawing the robots into each other's scans only if asked.

    Teammates are not drawn into the obstacle scan by default
    (``sensor.robots_in_scan: false``); they are detected separately (within r_fov and in
    line of sight, :func:`giwt.sensing.comm_neighbours`). With ``robots_in_scan`` true,
    every robot is a disc of ``radius`` in the others' scans (its own disc holds its pose
    and is ignored).

    Args:
        lidar: the lidar of the scene.
        poses: (N, 3) robot poses [x [m], y [m], yaw [rad]].
        radius: robot radius [m] (``robot.radius``).
        robots_in_scan: draw the robots (``sensor.robots_in_scan``).

    Returns:
        (N, beams) ranges [m].
    """
    poses = as_poses(poses)
    if not robots_in_scan:  # docs/design.md#robots-in-the-scan
        return lidar.scan_many(poses)
    discs = np.column_stack([poses[:, :2], np.full(poses.shape[0], float(radius))])
    return lidar.scan_many(poses, extra_circles=discs)
