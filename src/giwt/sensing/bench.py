"""Lidar speed: rays per second of the fast and pybullet backends on the same rays (SPEC 9).

``python -m giwt.bench`` calls :func:`benchmark_lidar`; the target is a ratio of at least
20 (pybullet ``rayTestBatch`` on one thread: about 0.23 M rays/s upstream).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from giwt.sensing.lidar import make_lidar


def random_free_poses(scene: Any, n: int, seed: int = 0, clearance: float | None = None
                      ) -> np.ndarray:
    """Uniform random poses whose position clears every obstacle and wall.

    Args:
        scene: a :class:`giwt.world.Scene`.
        n: number of poses.
        seed: seed of ``numpy.random.default_rng``.
        clearance: minimum distance [m] to obstacles (``robot.radius`` of the default
            config when None).

    Returns:
        (n, 3) poses [x [m], y [m], yaw [rad]].
    """
    if clearance is None:
        from giwt.config import default_cfg

        clearance = float(default_cfg().robot.radius)
    rng = np.random.default_rng(seed)
    out = np.empty((0, 3))
    w, h = scene.size
    for _ in range(1000):
        if out.shape[0] >= n:
            break
        xy = rng.uniform((0.0, 0.0), (w, h), size=(2 * n, 2))
        xy = xy[scene.clearance(xy[:, 0], xy[:, 1]) > clearance]
        yaw = rng.uniform(-np.pi, np.pi, size=(xy.shape[0], 1))
        out = np.concatenate([out, np.hstack([xy, yaw])])
    if out.shape[0] < n:
        raise RuntimeError(f"could not draw {n} free poses (clearance {clearance} m)")
    return out[:n]


def _rate(fn, rays: int, min_time: float) -> float:
    """Rays per second of ``fn`` run at least once and until ``min_time`` [s] has passed
    (best run)."""
    best = np.inf
    total = 0.0
    while total <= min_time:
        t0 = time.perf_counter()
        fn()
        dt = time.perf_counter() - t0
        best = min(best, dt)
        total += dt
    return rays / best


def benchmark_lidar(scene: Any, n_poses: int = 2000, beams: int = 360, seed: int = 0,
                    r_fov: float | None = None, min_time: float = 0.5) -> dict[str, float]:
    """Rays per second of both backends on the same random free poses of one scene.

    Numba is warmed up (compiled) before timing; each backend runs its whole batch of
    ``n_poses`` scans in one ``scan_many`` call, repeated until ``min_time`` has passed,
    and the best run counts.

    Args:
        scene: the scene to scan (walls included).
        n_poses: number of random free poses.
        beams: beams per scan.
        seed: seed of the poses.
        r_fov: maximum range [m] (``sensor.r_fov`` when None).
        min_time: minimum measuring time per backend [s].

    Returns:
        dict with ``fast_rays_per_s``, ``pybullet_rays_per_s``, ``ratio`` (fast / pybullet),
        ``rays``, ``n_poses``, ``beams``, ``agree_1cm`` (share of beams on which the two
        backends agree to 1 cm, both +inf counting as agreement) and ``max_abs_diff`` [m]
        over the beams both see as hits.
    """
    poses = random_free_poses(scene, n_poses, seed)
    rays = n_poses * beams
    fast = make_lidar(scene, "fast", beams, r_fov)
    bullet = make_lidar(scene, "pybullet", beams, r_fov)
    try:
        fast.scan_many(poses[:4])  # warm-up: numba compile / cache load
        r_fast = fast.scan_many(poses)
        r_bullet = bullet.scan_many(poses)
        fast_rate = _rate(lambda: fast.scan_many(poses), rays, min_time)
        bullet_rate = _rate(lambda: bullet.scan_many(poses), rays, min_time)
    finally:
        bullet.close()
        fast.close()
    both_inf = np.isinf(r_fast) & np.isinf(r_bullet)
    both_hit = np.isfinite(r_fast) & np.isfinite(r_bullet)
    diff = np.abs(np.where(both_hit, r_fast, 0.0) - np.where(both_hit, r_bullet, 0.0))
    agree = both_inf | (both_hit & (diff <= 0.01))
    return {
        "fast_rays_per_s": float(fast_rate),
        "pybullet_rays_per_s": float(bullet_rate),
        "ratio": float(fast_rate / bullet_rate),
        "rays": int(rays),
        "n_poses": int(n_poses),
        "beams": int(beams),
        "agree_1cm": float(agree.mean()),
        "max_abs_diff": float(diff.max()) if both_hit.any() else 0.0,
    }
