"""Scene objects and the ``giwt-scene/1`` JSON interchange format (docs/design.md#world).

A scene is one 20 m x 20 m walled map with its obstacles and robots. Coordinates are
metres, origin at a corner, x right, y up; angles are radians, counter-clockwise.
"""

from __future__ import annotations

import json
import math
import numbers
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from giwt.utils import atomic_path

FORMAT = "giwt-scene/1"


#: The file name of scene ``index`` in a scene set's directory, and its glob.
SCENE_FILE, SCENE_GLOB = "scene_{:05d}.json", "scene_*.json"


def scene_path(scenes_dir: str | os.PathLike, index: int) -> Path:
    """The file of scene ``index`` in a scene set's directory (``scene_00007.json``)."""
    return Path(scenes_dir) / SCENE_FILE.format(int(index))


def scene_files(scenes_dir: str | os.PathLike) -> dict[int, Path]:
    """Every scene file of a scene set's directory by its index, in index order."""
    found = {int(f.stem.split("_")[1]): f for f in Path(scenes_dir).glob(SCENE_GLOB)}
    return dict(sorted(found.items()))


class SceneFormatError(ValueError):
    """A scene file or dict is malformed; the message names the offending field."""


@dataclass(frozen=True)
class Box:
    """A rectangular prism seen from above: centre [m], side lengths [m], yaw [rad]."""

    center: tuple[float, float]
    size: tuple[float, float]
    yaw: float = 0.0

    type = "box"

    def distance(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Euclidean distance [m] from points to the box (0 inside)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = np.asarray(x) - self.center[0], np.asarray(y) - self.center[1]
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        ex = np.maximum(np.abs(lx) - self.size[0] / 2, 0.0)
        ey = np.maximum(np.abs(ly) - self.size[1] / 2, 0.0)
        return np.hypot(ex, ey)

    def extent(self) -> tuple[float, float, float, float]:
        """Axis-aligned bounds (xmin, ymin, xmax, ymax) [m]."""
        c, s = abs(math.cos(self.yaw)), abs(math.sin(self.yaw))
        hx = c * self.size[0] / 2 + s * self.size[1] / 2
        hy = s * self.size[0] / 2 + c * self.size[1] / 2
        return (self.center[0] - hx, self.center[1] - hy, self.center[0] + hx, self.center[1] + hy)

    def to_dict(self) -> dict[str, Any]:
        """The box as a JSON-ready dict, the form a scene file stores."""
        return {
            "type": "box",
            "center": list(self.center),
            "size": list(self.size),
            "yaw": self.yaw,
        }


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder seen from above: centre [m] and radius [m]."""

    center: tuple[float, float]
    radius: float

    type = "cylinder"

    def distance(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Euclidean distance [m] from points to the disc (0 inside)."""
        d = np.hypot(np.asarray(x) - self.center[0], np.asarray(y) - self.center[1])
        return np.maximum(d - self.radius, 0.0)

    def extent(self) -> tuple[float, float, float, float]:
        """Axis-aligned bounds (xmin, ymin, xmax, ymax) [m]."""
        x, y, r = self.center[0], self.center[1], self.radius
        return (x - r, y - r, x + r, y + r)

    def to_dict(self) -> dict[str, Any]:
        """The cylinder as a JSON-ready dict, the form a scene file stores."""
        return {"type": "cylinder", "center": list(self.center), "radius": self.radius}


@dataclass
class Robot:
    """A robot's task: start position [m], initial yaw [rad] and goal position [m]."""

    start: np.ndarray
    yaw: float
    goal: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        """The robot's task as a JSON-ready dict of plain floats, the form a scene file stores."""
        return {
            "start": [float(v) for v in self.start],
            "yaw": float(self.yaw),
            "goal": [float(v) for v in self.goal],
        }


@dataclass
class Scene:
    """One map: its size [m], type (A/B/C), task (I/II), seed, obstacles and robots."""

    size: tuple[float, float] = (20.0, 20.0)
    map_type: str = "A"
    task: str = "I"
    seed: int = 0
    obstacles: list[Box | Cylinder] = field(default_factory=list)
    robots: list[Robot] = field(default_factory=list)

    # ------------------------------------------------------------------ geometry
    def wall_boxes(self, thickness: float) -> list[Box]:
        """The four boundary walls, ``thickness`` [m] (``world.wall_thickness``) thick,
        their inner faces on the map edges (docs/design.md#world).
        """
        w, h, t = self.size[0], self.size[1], thickness
        return [
            Box((w / 2, -t / 2), (w + 2 * t, t)),
            Box((w / 2, h + t / 2), (w + 2 * t, t)),
            Box((-t / 2, h / 2), (t, h + 2 * t)),
            Box((w + t / 2, h / 2), (t, h + 2 * t)),
        ]

    def geometry(
        self, walls: bool = True, *, wall_thickness: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Obstacles as arrays for the casters: boxes (N, 5) [cx, cy, sx, sy, yaw] and
        circles (M, 3) [cx, cy, r], walls included as boxes by default.

        Args:
            walls: add the four boundary walls.
            wall_thickness: their thickness [m], ``world.wall_thickness`` (required, so
                that no caller falls back to a copy of the conf value).

        Raises:
            ValueError: a wall thickness that is not a finite number > 0.
        """
        if (
            isinstance(wall_thickness, bool)
            or not isinstance(wall_thickness, numbers.Real)
            or not math.isfinite(wall_thickness)
            or wall_thickness <= 0
        ):
            raise ValueError(
                f"world.wall_thickness={wall_thickness!r}: must be a finite thickness > 0 [m]"
            )
        items = list(self.obstacles) + (self.wall_boxes(float(wall_thickness)) if walls else [])
        boxes = [(*o.center, *o.size, o.yaw) for o in items if isinstance(o, Box)]
        circles = [(*o.center, o.radius) for o in items if isinstance(o, Cylinder)]
        return (
            np.array(boxes, dtype=np.float64).reshape(-1, 5),
            np.array(circles, dtype=np.float64).reshape(-1, 3),
        )

    def clearance(self, x, y, walls: bool = True) -> np.ndarray:
        """Distance [m] from points to the nearest obstacle (and wall), 0 inside one."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        d = np.full(np.broadcast(x, y).shape, np.inf)
        for o in self.obstacles:
            d = np.minimum(d, o.distance(x, y))
        if walls:
            d = np.minimum.reduce([d, x, y, self.size[0] - x, self.size[1] - y])
            d = np.maximum(d, 0.0)
        return d

    # ------------------------------------------------------------------ JSON I/O
    def to_dict(self) -> dict[str, Any]:
        """The ``giwt-scene/1`` dict of this scene."""
        return {
            "format": FORMAT,
            "size": [float(self.size[0]), float(self.size[1])],
            "map_type": self.map_type,
            "task": self.task,
            "seed": int(self.seed),
            "obstacles": [o.to_dict() for o in self.obstacles],
            "robots": [r.to_dict() for r in self.robots],
        }

    @classmethod
    def from_dict(cls, d: Any, source: str = "scene") -> Scene:
        """Build a scene from a ``giwt-scene/1`` dict, refusing malformed fields by name."""
        if not isinstance(d, dict):
            raise SceneFormatError(f"{source}: top level must be an object, got {type(d).__name__}")
        fmt = d.get("format")
        if fmt != FORMAT:
            raise SceneFormatError(f"{source}: field 'format' must be {FORMAT!r}, got {fmt!r}")
        size = _vec(d, "size", source)
        if min(size) <= 0:
            raise SceneFormatError(f"{source}: field 'size' must be positive, got {size}")
        map_type = _field(d, "map_type", source)
        if map_type not in ("A", "B", "C"):
            raise SceneFormatError(
                f"{source}: field 'map_type' must be A, B or C, got {map_type!r}"
            )
        task = _field(d, "task", source)
        if task not in ("I", "II"):
            raise SceneFormatError(f"{source}: field 'task' must be I or II, got {task!r}")
        seed = _field(d, "seed", source)
        if not isinstance(seed, int) or isinstance(seed, bool):
            raise SceneFormatError(f"{source}: field 'seed' must be an integer, got {seed!r}")
        obstacles = []
        for where, o in _objects(d, "obstacles", source):
            kind = o.get("type")
            center = tuple(_vec(o, "center", source, where))
            if kind == "box":
                sz = tuple(_vec(o, "size", source, where))
                if min(sz) <= 0:
                    raise SceneFormatError(
                        f"{source}: field '{where}.size' must be positive, got {list(sz)}"
                    )
                obstacles.append(Box(center, sz, _num(o, "yaw", source, where)))
            elif kind == "cylinder":
                r = _num(o, "radius", source, where)
                if r <= 0:
                    raise SceneFormatError(f"{source}: field '{where}.radius' must be > 0, got {r}")
                obstacles.append(Cylinder(center, r))
            else:
                raise SceneFormatError(
                    f"{source}: field '{where}.type' must be 'box' or 'cylinder', got {kind!r}"
                )
        robots = []
        for where, r in _objects(d, "robots", source):
            start = np.array(_vec(r, "start", source, where))
            goal = np.array(_vec(r, "goal", source, where))
            robots.append(Robot(start, _num(r, "yaw", source, where), goal))
        return cls(tuple(size), map_type, task, seed, obstacles, robots)

    def save(self, path: str | os.PathLike) -> None:
        """Write the scene JSON atomically (deterministic bytes)."""
        with atomic_path(path) as tmp:
            tmp.write_text(json.dumps(self.to_dict(), indent=1) + "\n")

    @classmethod
    def load(cls, path: str | os.PathLike) -> Scene:
        """Read and validate a scene JSON file; errors name the file and the field."""
        path = Path(path)
        try:
            d = json.loads(path.read_text())
        except FileNotFoundError:
            raise SceneFormatError(f"{path}: no such scene file") from None
        except (json.JSONDecodeError, UnicodeDecodeError) as err:  # JSON only, never unpickled
            raise SceneFormatError(f"{path}: not valid JSON ({err})") from None
        return cls.from_dict(d, source=str(path))


def _field(d: dict, key: str, source: str, where: str = "") -> Any:
    name = f"{where}.{key}" if where else key
    if key not in d:
        raise SceneFormatError(f"{source}: missing field '{name}'")
    return d[key]


def _num(d: dict, key: str, source: str, where: str = "") -> float:
    v = _field(d, key, source, where)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        name = f"{where}.{key}" if where else key
        raise SceneFormatError(f"{source}: field '{name}' must be a finite number, got {v!r}")
    return float(v)


def _vec(d: dict, key: str, source: str, where: str = "") -> list[float]:
    v = _field(d, key, source, where)
    name = f"{where}.{key}" if where else key
    if (
        not isinstance(v, list)
        or len(v) != 2
        or not all(
            isinstance(t, (int, float)) and not isinstance(t, bool) and math.isfinite(t) for t in v
        )
    ):
        raise SceneFormatError(f"{source}: field '{name}' must be a list of two numbers, got {v!r}")
    return [float(t) for t in v]


def _objects(d: dict, key: str, source: str):
    """Yield ('key[i]', item) for a list of objects, refusing items that are not objects."""
    for i, item in enumerate(_list(d, key, source)):
        where = f"{key}[{i}]"
        if not isinstance(item, dict):
            raise SceneFormatError(f"{source}: field '{where}' must be an object")
        yield where, item


def _list(d: dict, key: str, source: str) -> list:
    v = _field(d, key, source)
    if not isinstance(v, list):
        raise SceneFormatError(f"{source}: field '{key}' must be a list, got {type(v).__name__}")
    return v
