"""``python -m giwt.bench lidar``: rays per second of the fast and pybullet lidars.

See docs/design.md#performance-targets.

Both backends scan the same random free poses of one scene; the target is a ratio of at
least 20 (pybullet ``rayTestBatch`` on one thread: about 0.23 M rays/s upstream). The
report also says how far the two agree on those rays.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from giwt.sensing import make_lidar, random_free_poses


def _rate(fn, rays: int, min_time: float) -> float:
    """Rays per second of ``fn`` run at least once and until ``min_time`` [s] has passed
    (best run).
    """
    best = np.inf
    total = 0.0
    while total <= min_time:
        t0 = time.perf_counter()
        fn()
        dt = time.perf_counter() - t0
        best = min(best, dt)
        total += dt
    return rays / best


def benchmark_lidar(
    scene: Any,
    cfg: Any,
    n_poses: int = 2000,
    beams: int = 360,
    seed: int = 0,
    min_time: float = 0.5,
) -> dict[str, float]:
    """Rays per second of both backends on the same random free poses of one scene.

    Numba is warmed up (compiled) before timing; each backend runs its whole batch of
    ``n_poses`` scans in one ``scan_many`` call, repeated until ``min_time`` has passed,
    and the best run counts.

    Args:
        scene: the scene to scan (walls included).
        cfg: config of the lidar (``sensor.r_fov``, ``sensor.height``, the walls'
            ``world.wall_thickness``) and of the poses' clearance (``robot.radius``).
        n_poses: number of random free poses.
        beams: beams per scan.
        seed: seed of the poses.
        min_time: minimum measuring time per backend [s].

    Returns:
        dict with ``fast_rays_per_s``, ``pybullet_rays_per_s``, ``ratio`` (fast / pybullet),
        ``rays``, ``n_poses``, ``beams``, ``agree_1cm`` (share of beams on which the two
        backends agree to 1 cm, both +inf counting as agreement) and ``max_abs_diff`` [m]
        over the beams both see as hits.
    """
    poses = random_free_poses(scene, n_poses, seed, float(cfg.robot.radius))
    rays = n_poses * beams
    r_fov, height = float(cfg.sensor.r_fov), float(cfg.sensor.height)
    walls = float(cfg.world.wall_thickness)
    fast = make_lidar(scene, "fast", beams, r_fov, height, wall_thickness=walls)
    bullet = make_lidar(scene, "pybullet", beams, r_fov, height, wall_thickness=walls)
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


def run(cfg: Any, seed: int = 0) -> dict:
    """Fast caster against pybullet ``rayTestBatch``: rays/s on the same scene and rays."""
    from giwt.world import generate_scene

    return benchmark_lidar(
        generate_scene("C", "I", seed, cfg),
        cfg,
        n_poses=2000,
        beams=int(cfg.sensor.beams),
        seed=seed,
    )
