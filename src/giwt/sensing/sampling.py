"""Random robot poses in the free space of a scene: test and benchmark inputs.

See docs/design.md#performance-targets.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def random_free_poses(scene: Any, n: int, seed: int, clearance: float) -> np.ndarray:
    """Uniform random poses whose position clears every obstacle and wall.

    Args:
        scene: a :class:`giwt.world.Scene`.
        n: number of poses.
        seed: seed of ``numpy.random.default_rng``.
        clearance: minimum distance [m] to obstacles (e.g. ``robot.radius``).

    Returns:
        (n, 3) poses [x [m], y [m], yaw [rad]].
    """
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
