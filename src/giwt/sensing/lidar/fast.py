"""The ``fast`` lidar backend: the exact numba 2D caster of :mod:`giwt.sensing.raycast`.

See docs/design.md#sensing.

A scan culls the shapes within range of each pose once, then intersects every beam with
them analytically (see :mod:`giwt.sensing.raycast`; a shape holding the pose is ignored).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from giwt.sensing.lidar.base import Lidar
from giwt.sensing.raycast import cull_shapes, first_hit, prepared_geometry


@njit(cache=True)
def _scan_kernel(poses, cos_off, sin_off, boxes, circles, max_range, out):  # pragma: no cover
    """Fill out (N, beams) with the scans of ``poses``; beam b at yaw + offset[b]."""
    bl = np.empty((boxes.shape[0], 6))
    cl = np.empty((circles.shape[0], 3))
    nb = cos_off.shape[0]
    for i in range(poses.shape[0]):
        x = poses[i, 0]
        y = poses[i, 1]
        cy = math.cos(poses[i, 2])
        sy = math.sin(poses[i, 2])
        m, k = cull_shapes(x, y, boxes, circles, max_range, bl, cl)
        for b in range(nb):
            dx = cy * cos_off[b] - sy * sin_off[b]
            dy = sy * cos_off[b] + cy * sin_off[b]
            out[i, b] = first_hit(dx, dy, bl, m, cl, k, max_range)


class FastLidar(Lidar):
    """The numba lidar backend (see the module docstring).

    Args:
        geometry (tuple): (boxes (B, 5), circles (C, 3)) of the static scene, walls included.
        beams (int): number of beams.
        r_fov (float): maximum range [m].
        height (float): scan plane height [m] (kept for the interface; the caster is 2D).
    """

    backend = "fast"

    def __init__(self, geometry, beams: int, r_fov: float, height: float) -> None:
        super().__init__(beams, r_fov, height)
        self._boxes, self._circles = prepared_geometry(geometry)
        self._cos_off = np.cos(self.offsets)
        self._sin_off = np.sin(self.offsets)

    def _scan(self, poses: np.ndarray, extra: np.ndarray) -> np.ndarray:
        circles = self._circles if extra.shape[0] == 0 else np.concatenate([self._circles, extra])
        out = np.empty((poses.shape[0], self.beams), dtype=np.float64)
        _scan_kernel(poses, self._cos_off, self._sin_off, self._boxes, circles, self.r_fov, out)
        return out
