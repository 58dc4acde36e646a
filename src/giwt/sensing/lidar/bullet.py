"""The ``pybullet`` lidar backend: ``rayTestBatch`` on the extruded scene.

See docs/design.md#sensing and docs/design.md#tool-pitfalls.

Each lidar owns a DIRECT-mode physics client (every call passes its ``physicsClientId``,
so several lidars coexist). Obstacles are extruded to 1 m: boxes as ``GEOM_BOX`` with half
extents (sx/2, sy/2, 0.5) at z = 0.5 with their yaw, cylinders as ``GEOM_CYLINDER`` of
height 1, and the four boundary walls as boxes. Rays are cast horizontally at z = height;
a range is ``hitFraction * r_fov`` and a ray with no hit (objectUniqueId -1) reads +inf.

``rayTestBatch`` returns at most 16,383 results a call on Linux (passing 16,384 silently
drops one, docs/design.md#tool-pitfalls), so the rays are sent in chunks of
:data:`RAY_BATCH_CAP`. It uses one thread by default (``numThreads=1``), which is what the
benchmark compares against.
"""

from __future__ import annotations

import weakref

import numpy as np

from giwt.sensing.lidar.base import OBSTACLE_HEIGHT, Lidar

#: Largest batch ``rayTestBatch`` answers in full (docs/design.md#tool-pitfalls).
RAY_BATCH_CAP = 16383


def _disconnect(client: int) -> None:
    import pybullet as p

    try:
        p.disconnect(physicsClientId=client)
    except p.error:  # already gone
        pass


class BulletLidar(Lidar):
    """The pybullet reference backend (see the module docstring).

    Args:
        geometry (tuple): (boxes (B, 5) [cx, cy, sx, sy, yaw], circles (C, 3) [cx, cy, r])
            of the static scene, walls included.
        beams (int): number of beams.
        r_fov (float): maximum range [m].
        height (float): scan plane height [m].
        num_threads (int, optional): ``rayTestBatch`` threads. (default: 1)
    """

    backend = "pybullet"

    def __init__(
        self, geometry, beams: int, r_fov: float, height: float, num_threads: int = 1
    ) -> None:
        import pybullet as p

        super().__init__(beams, r_fov, height)
        self._p = p
        self.num_threads = int(num_threads)
        self.client = p.connect(p.DIRECT)
        if self.client < 0:  # pragma: no cover - pybullet refuses a client
            raise RuntimeError("pybullet.connect(DIRECT) failed")
        self._finalizer = weakref.finalize(self, _disconnect, self.client)
        self._cylinder_shapes: dict[float, int] = {}
        boxes, circles = geometry
        half_z = OBSTACLE_HEIGHT / 2
        for cx, cy, sx, sy, yaw in np.asarray(boxes, dtype=float).reshape(-1, 5):
            shape = p.createCollisionShape(
                p.GEOM_BOX, halfExtents=[sx / 2, sy / 2, half_z], physicsClientId=self.client
            )
            p.createMultiBody(
                0,
                shape,
                basePosition=[cx, cy, half_z],
                baseOrientation=p.getQuaternionFromEuler([0.0, 0.0, yaw]),
                physicsClientId=self.client,
            )
        for cx, cy, r in np.asarray(circles, dtype=float).reshape(-1, 3):
            self._add_cylinder(cx, cy, r)

    def _add_cylinder(self, cx: float, cy: float, r: float) -> int:
        p = self._p
        shape = self._cylinder_shapes.get(float(r))
        if shape is None:
            shape = p.createCollisionShape(
                p.GEOM_CYLINDER,
                radius=float(r),
                height=OBSTACLE_HEIGHT,
                physicsClientId=self.client,
            )
            self._cylinder_shapes[float(r)] = shape
        return p.createMultiBody(
            0, shape, basePosition=[cx, cy, OBSTACLE_HEIGHT / 2], physicsClientId=self.client
        )

    def _scan(self, poses: np.ndarray, extra: np.ndarray) -> np.ndarray:
        if not self._finalizer.alive:
            raise RuntimeError("this pybullet lidar is closed")
        temporary = [self._add_cylinder(cx, cy, r) for cx, cy, r in extra]
        try:
            angles = (poses[:, 2:3] + self.offsets[None, :]).reshape(-1)
            origins = np.repeat(poses[:, :2], self.beams, axis=0)
            ranges = self.cast(origins, angles)
        finally:
            for body in temporary:
                self._p.removeBody(body, physicsClientId=self.client)
        return ranges.reshape(poses.shape[0], self.beams)

    def cast(self, origins: np.ndarray, angles: np.ndarray) -> np.ndarray:
        """Cast rays of length r_fov at z = height, in chunks under the batch cap.

        Args:
            origins: (N, 2) ray origins [m].
            angles: (N,) world ray angles [rad].

        Returns:
            (N,) ranges [m], +inf for no hit.
        """
        n = origins.shape[0]
        start = np.empty((n, 3))
        start[:, :2] = origins
        start[:, 2] = self.height
        end = start.copy()
        end[:, 0] += self.r_fov * np.cos(angles)
        end[:, 1] += self.r_fov * np.sin(angles)
        out = np.empty(n, dtype=np.float64)
        for lo in range(0, n, RAY_BATCH_CAP):
            hi = min(lo + RAY_BATCH_CAP, n)
            res = self._p.rayTestBatch(
                start[lo:hi], end[lo:hi], numThreads=self.num_threads, physicsClientId=self.client
            )
            if len(res) != hi - lo:  # pragma: no cover - would be a pybullet regression
                raise RuntimeError(f"rayTestBatch answered {len(res)} of {hi - lo} rays")
            ids = np.fromiter((r[0] for r in res), dtype=np.int64, count=hi - lo)
            frac = np.fromiter((r[2] for r in res), dtype=np.float64, count=hi - lo)
            out[lo:hi] = np.where(ids >= 0, frac * self.r_fov, np.inf)
        return out

    def close(self) -> None:
        """Disconnect the physics client (also done on garbage collection)."""
        self._finalizer()
