"""Random scene generation for map types A/B/C and tasks I/II.

See docs/design.md#world and, for the choices the paper leaves open, docs/design.md#cylinder-size,
docs/design.md#goal-distance, docs/design.md#start-and-goal-strips and
docs/design.md#robot-redraws.

Everything is drawn from ``numpy.random.default_rng`` seeded by the scene seed, so the
same seed and parameters give the same scene, byte for byte once saved.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from omegaconf import DictConfig, ListConfig
from scipy import ndimage

from giwt.world.grid import occupancy_grid, world_to_cell
from giwt.world.scene import Box, Cylinder, Robot, Scene

#: The config sections :class:`SceneParams` reads its fields from.
SCENE_SECTIONS = ("world", "robot", "task")


@dataclass(frozen=True)
class SceneParams:
    """Generation parameters, read from the ``world``, ``robot`` and ``task`` configs
    (:meth:`from_cfg`; no field has a code default, conf/ holds every value).
    """

    size: tuple[float, float]  # [m]
    resolution: float  # [m]
    min_obstacles: int
    max_obstacles: int
    box_min: float  # [m]
    box_max: float  # [m]
    cylinder_min: float  # [m]
    cylinder_max: float  # [m]
    cylinder_size: str  # diameter|radius (docs/design.md#cylinder-size)
    mix_box_prob: float
    max_resample: int
    count: int
    radius: float  # [m]
    r_protect: float  # [m]
    min_goal_dist: float  # [m] (docs/design.md#goal-distance)
    column_x: float  # [m]
    goal_x: float  # [m]
    strip_width: float  # [m] (docs/design.md#start-and-goal-strips)
    goal_jitter: float  # [m]
    snapshot_column_x: tuple[float, float]  # [m] (docs/design.md#robot-redraws)
    snapshot_jitter: float  # [m]

    @classmethod
    def from_cfg(cls, cfg: DictConfig, **overrides) -> SceneParams:
        """Read the fields from a composed config; ``overrides`` replace single fields.

        Raises:
            TypeError: an override that is no field.
            ConfigError: a field that the config lacks.
        """
        from giwt.config import ConfigError

        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(overrides) - set(names))
        if unknown:
            raise TypeError(f"unknown scene parameter(s) {unknown}; known: {sorted(names)}")
        values = {}
        for section in SCENE_SECTIONS:
            for key, value in cfg[section].items():
                if key in names:
                    values[key] = tuple(value) if isinstance(value, ListConfig) else value
        values.update(overrides)
        missing = [n for n in names if n not in values]
        if missing:
            raise ConfigError(
                f"scene parameter(s) {missing} are in none of the config sections {SCENE_SECTIONS}"
            )
        return cls(**values)


def scene_seed(base: int, dataset_number: int, index: int) -> int:
    """Seed of map ``index`` of a dataset: disjoint ranges per dataset."""
    return int(base) + 1_000_000 * int(dataset_number) + int(index)


def generate_scene(map_type: str, task: str, seed: int, cfg: DictConfig, **overrides) -> Scene:
    """Generate a reachability-checked scene with ``count`` robots.

    Args:
        map_type: "A" (boxes), "B" (cylinders) or "C" (mix).
        task: "I" (random starts and goals) or "II" (a column crossing the map).
        seed: the scene seed.
        cfg: the composed config (``world``, ``robot``, ``task``).
        **overrides: any :class:`SceneParams` field, e.g. ``count=3``.
    """
    if map_type not in ("A", "B", "C"):
        raise ValueError(f"map_type={map_type!r}: must be 'A', 'B' or 'C'")
    if task not in ("I", "II"):
        raise ValueError(f"task={task!r}: must be 'I' or 'II'")
    p = SceneParams.from_cfg(cfg, **overrides)
    for attempt in range(p.max_resample):
        rng = np.random.default_rng([int(seed), attempt])
        scene = Scene(
            tuple(p.size), map_type, task, int(seed), draw_obstacles(map_type, task, rng, p)
        )
        free = ~occupancy_grid(scene, p.resolution, p.r_protect)
        labels = free_components(free)
        robots = (place_task1_robots if task == "I" else place_task2_robots)(scene, labels, rng, p)
        if robots is not None:
            scene.robots = robots
            return scene
    raise RuntimeError(
        f"could not place {p.count} robots with reachable goals in "
        f"{p.max_resample} attempts (seed={seed}, map_type={map_type}, task={task})"
    )


def draw_obstacles(
    map_type: str, task: str, rng: np.random.Generator, p: SceneParams
) -> list[Box | Cylinder]:
    """Draw 10-30 boxes/cylinders with uniform centres; Task II keeps the strips clear."""
    n = int(rng.integers(p.min_obstacles, p.max_obstacles + 1))
    obstacles: list[Box | Cylinder] = []
    while len(obstacles) < n:
        is_box = map_type == "A" or (map_type == "C" and rng.random() < p.mix_box_prob)
        center = (float(rng.uniform(0, p.size[0])), float(rng.uniform(0, p.size[1])))
        if is_box:
            size = (
                float(rng.uniform(p.box_min, p.box_max)),
                float(rng.uniform(p.box_min, p.box_max)),
            )
            o = Box(center, size, float(rng.uniform(0, math.pi)))
        else:
            s = float(rng.uniform(p.cylinder_min, p.cylinder_max))
            # docs/design.md#cylinder-size: s is the diameter by default
            o = Cylinder(center, s / 2 if p.cylinder_size == "diameter" else s)
        if task == "II":  # start and goal strips stay free (docs/design.md#start-and-goal-strips)
            x0, _, x1, _ = o.extent()
            if x0 < p.strip_width or x1 > p.size[0] - p.strip_width:
                continue
        obstacles.append(o)
    return obstacles


def free_components(free: np.ndarray) -> np.ndarray:
    """Label 4-connected free regions (equal to 8-connected without corner cutting)."""
    labels, _ = ndimage.label(free)
    return labels


def _component(labels: np.ndarray, xy, res: float) -> int:
    i, j = world_to_cell(xy, res)
    if not (0 <= i < labels.shape[0] and 0 <= j < labels.shape[1]):
        return 0
    return int(labels[i, j])


def _clear(scene: Scene, xy, others: list, p: SceneParams) -> bool:
    if scene.clearance(xy[0], xy[1]) < p.r_protect:
        return False
    return all(math.dist(xy, o) >= 2 * p.r_protect for o in others)


def _facing(start, goal) -> float:
    return math.atan2(goal[1] - start[1], goal[0] - start[0])


def place_task1_robots(
    scene: Scene, labels: np.ndarray, rng: np.random.Generator, p: SceneParams
) -> list[Robot] | None:
    """Uniform free starts and reachable goals at least ``min_goal_dist`` away.

    See docs/design.md#goal-distance.
    """
    starts: list[tuple[float, float]] = []
    goals: list[tuple[float, float]] = []
    tries = 0
    while len(starts) < p.count:
        tries += 1
        if tries > p.max_resample * p.count:
            return None
        s = (float(rng.uniform(0, p.size[0])), float(rng.uniform(0, p.size[1])))
        cs = _component(labels, s, p.resolution)
        if cs == 0 or not _clear(scene, s, starts + goals, p):
            continue
        for _ in range(p.max_resample):
            g = (float(rng.uniform(0, p.size[0])), float(rng.uniform(0, p.size[1])))
            if (
                math.dist(s, g) >= p.min_goal_dist
                and _component(labels, g, p.resolution) == cs
                and _clear(scene, g, starts + goals + [s], p)
            ):
                starts.append(s)
                goals.append(g)
                break
    return [
        Robot(np.array(s), _facing(s, g), np.array(g)) for s, g in zip(starts, goals, strict=True)
    ]


def place_task2_robots(
    scene: Scene,
    labels: np.ndarray,
    rng: np.random.Generator,
    p: SceneParams,
    column_x: float | None = None,
    jitter: float = 0.0,
) -> list[Robot] | None:
    """A column at ``column_x`` evenly spaced in y, goals at ``goal_x``.

    See docs/design.md#robot-redraws.

    Robots whose jittered start is not clear are skipped when ``jitter`` > 0 (snapshots);
    in a full scene every robot must be placed and reach its goal, or None is returned.
    """
    x = p.column_x if column_x is None else column_x
    robots: list[Robot] = []
    starts: list = []
    for k in range(p.count):
        y = p.size[1] * (k + 1) / (p.count + 1)
        s = (x + float(rng.uniform(-jitter, jitter)), y + float(rng.uniform(-jitter, jitter)))
        g = (p.goal_x, y + float(rng.uniform(-p.goal_jitter, p.goal_jitter)))
        cs = _component(labels, s, p.resolution)
        ok = cs != 0 and _clear(scene, s, starts, p) and _component(labels, g, p.resolution) == cs
        if not ok:
            if jitter > 0:
                continue
            return None
        starts.append(s)
        robots.append(Robot(np.array(s), _facing(s, g), np.array(g)))
    return robots


def redraw_robots(
    scene: Scene, rng: np.random.Generator, p: SceneParams, labels: np.ndarray | None = None
) -> Scene:
    """A snapshot of the same map with redrawn robots (expert data).

    See docs/design.md#robot-redraws.
    """
    if labels is None:
        labels = free_components(~occupancy_grid(scene, p.resolution, p.r_protect))
    if scene.task == "I":
        robots = place_task1_robots(scene, labels, rng, p) or []
    else:
        lo, hi = p.snapshot_column_x
        robots = (
            place_task2_robots(scene, labels, rng, p, float(rng.uniform(lo, hi)), p.snapshot_jitter)
            or []
        )
    return dataclasses.replace(scene, robots=robots)
