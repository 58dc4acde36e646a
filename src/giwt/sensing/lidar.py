"""Planar lidar: the common interface, the beam convention and the backend factory (SPEC 2).

A scan follows ``sensor_msgs/LaserScan``: ``angle_min`` = -pi relative to the robot's
heading, ``angle_increment`` = 2 pi / beams, ``range_max`` = r_fov, and a beam with no
return within range reads +inf (ROS REP 117). Beam k of a scan taken at heading ``yaw``
points at the world angle ``yaw - pi + 2 pi k / beams``.

Two backends give the same ranges: ``fast`` (:mod:`giwt.sensing.fast`, a numba 2D caster,
for the rollouts) and ``pybullet`` (:mod:`giwt.sensing.bullet`, ``rayTestBatch``, the
reference for expert data).
"""

from __future__ import annotations

import abc
import math
from typing import Any

import numpy as np

#: The backends :func:`make_lidar` knows.
BACKENDS = ("fast", "pybullet")

#: Height [m] to which the obstacles are extruded for the 3D backend (SPEC 2).
OBSTACLE_HEIGHT = 1.0


def beam_offsets(beams: int) -> np.ndarray:
    """Beam angles relative to the heading [rad]: ``-pi + 2 pi k / beams``.

    Args:
        beams: number of beams of the scan.

    Returns:
        (beams,) float64 array.
    """
    return -math.pi + 2.0 * math.pi * np.arange(int(beams), dtype=np.float64) / int(beams)


def scene_geometry(scene: Any) -> tuple[np.ndarray, np.ndarray]:
    """The caster geometry of a scene: ``scene.geometry()`` or an already built tuple.

    Args:
        scene: a :class:`giwt.world.Scene` (walls included) or a tuple
            (boxes (N, 5) [cx, cy, sx, sy, yaw], circles (M, 3) [cx, cy, r]).

    Returns:
        (boxes, circles) as contiguous float64 arrays.
    """
    if hasattr(scene, "geometry"):
        boxes, circles = scene.geometry()
    else:
        boxes, circles = scene
    boxes = np.ascontiguousarray(np.asarray(boxes, dtype=np.float64).reshape(-1, 5))
    circles = np.ascontiguousarray(np.asarray(circles, dtype=np.float64).reshape(-1, 3))
    return boxes, circles


def as_poses(poses: Any) -> np.ndarray:
    """Validate poses as a contiguous (N, 3) float64 array [x, y, yaw]."""
    arr = np.ascontiguousarray(np.asarray(poses, dtype=np.float64))
    if arr.ndim == 1 and arr.shape[0] == 3:
        arr = arr.reshape(1, 3)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"poses must have shape (N, 3) [x, y, yaw], got {arr.shape}")
    return arr


def as_circles(extra_circles: Any) -> np.ndarray:
    """Validate extra discs as a contiguous (K, 3) float64 array [cx, cy, r] (K may be 0)."""
    if extra_circles is None:
        return np.zeros((0, 3), dtype=np.float64)
    arr = np.ascontiguousarray(np.asarray(extra_circles, dtype=np.float64))
    if arr.size == 0:
        return np.zeros((0, 3), dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"extra_circles must have shape (K, 3) [cx, cy, r], got {arr.shape}")
    return arr


class Lidar(abc.ABC):
    """A planar 360-degree lidar over a static scene (``sensor_msgs/LaserScan`` conventions).

    Subclasses implement :meth:`_scan`. Shapes that contain a ray's origin are ignored,
    as Bullet does: a disc in ``extra_circles`` around the scanning robot itself does not
    blind it.

    Args:
        beams (int): number of beams, at least 8.
        r_fov (float): maximum range [m], > 0.
        height (float): scan plane height [m], in (0, 1) (obstacles are 1 m tall).

    Attributes:
        beams, r_fov, height, angle_min (-pi [rad]), angle_max [rad], angle_increment
        (2 pi / beams [rad]), range_min (0 [m]), range_max (= r_fov [m]).
    """

    backend = "abstract"

    def __init__(self, beams: int, r_fov: float, height: float) -> None:
        self.beams = int(beams)
        self.r_fov = float(r_fov)  # [m]
        self.height = float(height)  # [m]
        self.angle_min = -math.pi  # [rad]
        self.angle_increment = 2.0 * math.pi / self.beams  # [rad]
        self.angle_max = self.angle_min + (self.beams - 1) * self.angle_increment  # [rad]
        self.range_min = 0.0  # [m]
        self.range_max = self.r_fov  # [m]
        self.offsets = beam_offsets(self.beams)  # [rad]

    def scan(self, x: float, y: float, yaw: float) -> np.ndarray:
        """One scan from pose (x [m], y [m], yaw [rad]).

        Returns:
            (beams,) float64 ranges [m], +inf where a beam has no return.
        """
        return self.scan_many(np.array([[x, y, yaw]], dtype=np.float64))[0]

    def scan_many(self, poses: Any, extra_circles: Any = None) -> np.ndarray:
        """Scans from many poses at once.

        Args:
            poses: (N, 3) [x [m], y [m], yaw [rad]].
            extra_circles: optional (K, 3) discs [cx, cy, r] [m] added to the scene for
                this call only (e.g. other robots, SPEC D4); a disc holding a pose is
                ignored for that pose's beams.

        Returns:
            (N, beams) float64 ranges [m], +inf where a beam has no return.
        """
        return self._scan(as_poses(poses), as_circles(extra_circles))

    @abc.abstractmethod
    def _scan(self, poses: np.ndarray, extra: np.ndarray) -> np.ndarray:
        """The backend's cast of validated poses and extra discs."""

    def close(self) -> None:
        """Release backend resources (no-op unless the backend holds some)."""

    def __enter__(self) -> Lidar:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(backend={self.backend!r}, beams={self.beams}, "
                f"r_fov={self.r_fov}, height={self.height})")


def _sensor_cfg(cfg: Any = None) -> Any:
    if cfg is None:
        from giwt.config import default_cfg

        cfg = default_cfg()
    return cfg.sensor


def make_lidar(scene: Any, backend: str | None = None, beams: int | None = None,
               r_fov: float | None = None, height: float | None = None,
               *, cfg: Any = None) -> Lidar:
    """Build a lidar over a scene.

    Arguments left as None are read from ``cfg.sensor`` (the repository's default config
    when ``cfg`` is None): backend "fast", 360 beams, r_fov 2.5 m, height 0.2 m.

    Args:
        scene: a :class:`giwt.world.Scene` or a geometry tuple (boxes, circles).
        backend: "fast" (numba caster) or "pybullet" (``rayTestBatch`` reference).
        beams: number of beams, >= 8.
        r_fov: maximum range [m], > 0.
        height: scan plane height [m], in (0, 1).
        cfg: a composed config to read the defaults from.

    Returns:
        A :class:`Lidar`; call ``close()`` when done (pybullet holds a client).

    Raises:
        ValueError: unknown backend, or a bad beams / r_fov / height (the message names it).
    """
    if backend is None or beams is None or r_fov is None or height is None:
        s = _sensor_cfg(cfg)
        backend = s.backend if backend is None else backend
        beams = s.beams if beams is None else beams
        r_fov = s.r_fov if r_fov is None else r_fov
        height = s.height if height is None else height
    if backend not in BACKENDS:
        raise ValueError(f"unknown lidar backend={backend!r}: choose one of {BACKENDS}")
    if isinstance(beams, bool) or int(beams) != beams or beams < 8:
        raise ValueError(f"lidar beams={beams!r}: must be an integer >= 8")
    if not (math.isfinite(r_fov) and r_fov > 0):
        raise ValueError(f"lidar r_fov={r_fov!r}: must be a finite range > 0 [m]")
    if not (0 < height < OBSTACLE_HEIGHT):
        raise ValueError(f"lidar height={height!r}: must be in (0, {OBSTACLE_HEIGHT}) [m]")
    geometry = scene_geometry(scene)
    if backend == "fast":
        from giwt.sensing.fast import FastLidar

        return FastLidar(geometry, int(beams), float(r_fov), float(height))
    from giwt.sensing.bullet import BulletLidar

    return BulletLidar(geometry, int(beams), float(r_fov), float(height))


def scan_team(lidar: Lidar, poses: Any, radius: float | None = None,
              robots_in_scan: bool | None = None, *, cfg: Any = None) -> np.ndarray:
    """Scans of a whole team, drawing the robots into each other's scans only if asked.

    SPEC D4: teammates are not drawn into the obstacle scan by default
    (``sensor.robots_in_scan: false``); they are detected separately (within r_fov and in
    line of sight, :func:`giwt.sensing.comm_neighbours`). With ``robots_in_scan`` true,
    every robot is a disc of ``robot.radius`` in the others' scans (its own disc holds its
    pose and is ignored).

    Args:
        lidar: the lidar of the scene.
        poses: (N, 3) robot poses [x [m], y [m], yaw [rad]].
        radius: robot radius [m] (``robot.radius`` when None).
        robots_in_scan: draw the robots (``sensor.robots_in_scan`` when None).
        cfg: a composed config to read the defaults from (the default one when None).

    Returns:
        (N, beams) ranges [m].
    """
    poses = as_poses(poses)
    if robots_in_scan is None or radius is None:
        if cfg is None:
            from giwt.config import default_cfg

            cfg = default_cfg()
        robots_in_scan = cfg.sensor.robots_in_scan if robots_in_scan is None else robots_in_scan
        radius = cfg.robot.radius if radius is None else radius
    if not robots_in_scan:  # SPEC D4
        return lidar.scan_many(poses)
    discs = np.column_stack([poses[:, :2], np.full(poses.shape[0], float(radius))])
    return lidar.scan_many(poses, extra_circles=discs)
