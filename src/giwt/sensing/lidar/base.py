"""Planar lidar: the common interface and the beam convention (docs/design.md#sensing).

A scan follows ``sensor_msgs/LaserScan``: ``angle_min`` = -pi relative to the robot's
heading, ``angle_increment`` = 2 pi / beams, ``range_max`` = r_fov, and a beam with no
return within range reads +inf (ROS REP 117). Beam k of a scan taken at heading ``yaw``
points at the world angle ``yaw - pi + 2 pi k / beams``. The backends
(:mod:`giwt.sensing.lidar.fast`, :mod:`giwt.sensing.lidar.bullet`) implement
:meth:`Lidar._scan`.
"""

from __future__ import annotations

import abc
import math
from typing import Any

import numpy as np

#: Height [m] to which the obstacles are extruded for the 3D backend (docs/design.md#sensing).
OBSTACLE_HEIGHT = 1.0


def beam_offsets(beams: int) -> np.ndarray:
    """Beam angles relative to the heading [rad]: ``-pi + 2 pi k / beams``.

    Args:
        beams: number of beams of the scan.

    Returns:
        (beams,) float64 array.
    """
    return -math.pi + 2.0 * math.pi * np.arange(int(beams), dtype=np.float64) / int(beams)


def scene_geometry(
    scene: Any, wall_thickness: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The caster geometry of a scene: ``scene.geometry(...)`` or an already built tuple.

    Args:
        scene: a :class:`giwt.world.Scene` (walls included) or a tuple
            (boxes (N, 5) [cx, cy, sx, sy, yaw], circles (M, 3) [cx, cy, r]).
        wall_thickness: the walls' thickness [m], ``world.wall_thickness``: required for
            a Scene, refused for a tuple (whose walls are already built).

    Returns:
        (boxes, circles) as contiguous float64 arrays.

    Raises:
        ValueError: a Scene without ``wall_thickness``, or a tuple with one.
    """
    if hasattr(scene, "geometry"):
        if wall_thickness is None:
            raise ValueError(
                "a Scene's lidar geometry needs wall_thickness "
                "(world.wall_thickness [m]); pass it, or a (boxes, circles) tuple"
            )
        boxes, circles = scene.geometry(wall_thickness=wall_thickness)
    else:
        if wall_thickness is not None:
            raise ValueError(
                f"wall_thickness={wall_thickness!r} given with a (boxes, circles) "
                "tuple, whose walls are already built; pass a Scene instead"
            )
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
                this call only (e.g. other robots, docs/design.md#robots-in-the-scan); a
                disc holding a pose is ignored for that pose's beams.

        Returns:
            (N, beams) float64 ranges [m], +inf where a beam has no return.
        """
        return self._scan(as_poses(poses), as_circles(extra_circles))

    @abc.abstractmethod
    def _scan(self, poses: np.ndarray, extra: np.ndarray) -> np.ndarray:
        """The backend's cast of validated poses and extra discs."""

    def close(self) -> None:
        """Release backend resources (no-op unless the backend holds some)."""
        return None

    def __enter__(self) -> Lidar:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(backend={self.backend!r}, beams={self.beams}, "
            f"r_fov={self.r_fov}, height={self.height})"
        )
