"""Config checks: the mechanism, and the sections that say what a scene and a dataset are.

Each top-level section has one registered check (:func:`section_check`); the checks of
the stages that run on a scene (model, training, planner, evaluation, report) are in
:mod:`giwt.config.stage_checks`. A check raises :class:`ConfigError` naming field and value.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from omegaconf import DictConfig, OmegaConf

from giwt.config.base import (
    ARENA_SCENE_SECTIONS,
    KEYPOINTS,
    LIDAR_BACKENDS,
    MAP_TYPES,
    SPLIT_BY,
    TASKS,
    ConfigError,
)


def require(ok: bool, field: str, value: Any, why: str) -> None:
    """Raise a :class:`ConfigError` naming ``field`` and ``value`` unless ``ok``."""
    if not ok:
        refuse(field, value, why)


def require_known(values: Sequence[Any], known: Sequence[Any], field: str, what: str) -> None:
    """Refuse the first of ``values`` that is not one of ``known``, naming ``field``, the
    whole list, and the known ``what`` (dataset, model, pool)."""
    for name in values:
        require(
            name in known, field, list(values), f"unknown {what} {name!r}; known: {list(known)}"
        )


def refuse(field: str, value: Any, why: str) -> None:
    """Raise the :class:`ConfigError` of a bad ``field=value``, saying ``why``."""
    raise ConfigError(f"config field {field}={value!r}: {why}")


def require_positive(cfg: DictConfig, section: str, keys: Sequence[str]) -> None:
    """Require ``cfg[section][key] > 0`` for every key."""
    for key in keys:
        value = cfg[section][key]
        require(value > 0, f"{section}.{key}", value, "must be > 0")


def is_number(v: Any) -> bool:
    """Whether ``v`` is an int or a float (a YAML ``true`` is not a number)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool)


#: Validators by top-level config section (``validate_cfg`` runs those present).
SECTION_CHECKS: dict[str, Callable[[DictConfig], None]] = {}


def section_check(section: str) -> Callable:
    """Register a validator of one config section (the hook for new sections).

    :func:`giwt.config.validate_cfg` calls it with the whole config whenever ``section``
    is present.
    """

    def register(fn: Callable[[DictConfig], None]) -> Callable[[DictConfig], None]:
        SECTION_CHECKS[section] = fn
        return fn

    return register


@section_check("world")
def _check_world(cfg: DictConfig) -> None:
    w = cfg.world
    require(
        len(w.size) == 2 and all(v > 0 for v in w.size),
        "world.size",
        list(w.size),
        "must be two positive lengths [m]",
    )
    require_positive(
        cfg,
        "world",
        (
            "resolution",
            "wall_thickness",
            "box_min",
            "box_max",
            "cylinder_min",
            "cylinder_max",
            "max_resample",
        ),
    )
    require(
        w.cylinder_size in ("diameter", "radius"),
        "world.cylinder_size",
        w.cylinder_size,
        "must be 'diameter' or 'radius'",
    )
    require(
        0 <= w.min_obstacles <= w.max_obstacles,
        "world.min_obstacles",
        w.min_obstacles,
        f"must be in [0, world.max_obstacles={w.max_obstacles}]",
    )
    require(
        w.box_min <= w.box_max, "world.box_min", w.box_min, f"must be <= world.box_max={w.box_max}"
    )
    require(
        w.cylinder_min <= w.cylinder_max,
        "world.cylinder_min",
        w.cylinder_min,
        f"must be <= world.cylinder_max={w.cylinder_max}",
    )
    require(0 <= w.mix_box_prob <= 1, "world.mix_box_prob", w.mix_box_prob, "must be in [0, 1]")


@section_check("robot")
def _check_robot(cfg: DictConfig) -> None:
    r = cfg.robot
    require_positive(cfg, "robot", ("radius", "r_protect", "v_max", "w_max", "a_max"))
    require(
        r.r_protect >= r.radius,
        "robot.r_protect",
        r.r_protect,
        f"must be >= robot.radius={r.radius}",
    )
    require(r.count >= 1, "robot.count", r.count, "must be >= 1")


@section_check("task")
def _check_task(cfg: DictConfig) -> None:
    t, w = cfg.task, cfg.world
    require_positive(cfg, "task", ("min_goal_dist", "strip_width"))
    for key in ("goal_jitter", "snapshot_jitter"):
        require(t[key] >= 0, f"task.{key}", t[key], "must be >= 0")
    for key in ("column_x", "goal_x"):
        require(
            0 < t[key] < w.size[0],
            f"task.{key}",
            t[key],
            f"must lie inside the map (0, world.size[0]={w.size[0]})",
        )
    lo_hi = list(t.snapshot_column_x)
    require(
        len(lo_hi) == 2 and 0 < lo_hi[0] <= lo_hi[1] < w.size[0],
        "task.snapshot_column_x",
        lo_hi,
        f"must be [lo, hi] with 0 < lo <= hi < world.size[0]={w.size[0]}",
    )


@section_check("sensor")
def _check_sensor(cfg: DictConfig) -> None:
    s = cfg.sensor
    require(s.beams >= 8, "sensor.beams", s.beams, "must be >= 8")
    require(s.r_fov > 0, "sensor.r_fov", s.r_fov, "must be > 0")
    require(
        s.backend in LIDAR_BACKENDS, "sensor.backend", s.backend, f"must be one of {LIDAR_BACKENDS}"
    )
    require(
        s.map_size % 2 == 1 and s.map_size >= 3,
        "sensor.map_size",
        s.map_size,
        "must be odd and >= 3",
    )


@section_check("comm")
def _check_comm(cfg: DictConfig) -> None:
    require(cfg.comm.r_com > 0, "comm.r_com", cfg.comm.r_com, "must be > 0")


@section_check("ros")
def _check_ros(cfg: DictConfig) -> None:
    r = cfg.ros
    require_positive(cfg, "ros", ("stale_after", "lockstep_timeout"))
    for key in ("team_topic", "frame_id"):
        require(
            isinstance(r[key], str) and r[key] != "",
            f"ros.{key}",
            r[key],
            "must be a non-empty string",
        )
    require(
        r.team_topic.startswith("/"),
        "ros.team_topic",
        r.team_topic,
        "must be a global topic name (start with '/')",
    )


@section_check("arena")
def check_arena_cfg(cfg: DictConfig) -> None:
    """Refuse a bad ``arena`` section with a message naming the field (before any job).

    Raises:
        giwt.config.ConfigError: a non-positive map count, an unknown or empty policy
            list, an ``arena.scene`` key that its root section lacks, or an arena in
            which the column, the goals or the robots do not fit.
    """
    from giwt.registry import policy_names

    POLICIES = policy_names()  # noqa: N806 - the registry's names
    a = cfg.arena
    if not (isinstance(a.maps, int) and a.maps >= 1):
        refuse("arena.maps", a.maps, "must be a positive integer")
    if not (isinstance(a.seed, int) and a.seed >= 0):
        refuse("arena.seed", a.seed, "must be a non-negative integer")
    policies = list(a.policies)
    if not policies or any(p not in POLICIES for p in policies):
        refuse("arena.policies", policies, f"must be a non-empty list of {', '.join(POLICIES)}")
    for section, values in a.scene.items():
        if section not in ARENA_SCENE_SECTIONS:
            refuse(
                f"arena.scene.{section}", dict(values), f"only {ARENA_SCENE_SECTIONS} may be set"
            )
        for key in values:
            if key not in cfg[section]:
                refuse(f"arena.scene.{section}.{key}", values[key], f"{section} has no such key")
    m = OmegaConf.merge(cfg, a.scene)
    w, t, r = m.world, m.task, m.robot
    if not (len(w.size) == 2 and all(v > 0 for v in w.size)):
        refuse("arena.scene.world.size", list(w.size), "must be two positive lengths [m]")
    if not 0 <= w.min_obstacles <= w.max_obstacles:
        refuse(
            "arena.scene.world.min_obstacles",
            [w.min_obstacles, w.max_obstacles],
            "need 0 <= min_obstacles <= max_obstacles",
        )
    if not (isinstance(r.count, int) and r.count >= 1):
        refuse("arena.scene.robot.count", r.count, "must be a positive integer")
    if not 0 < t.column_x < t.strip_width:
        refuse(
            "arena.scene.task.column_x",
            t.column_x,
            f"must lie in the obstacle-free start strip (0, task.strip_width={t.strip_width})",
        )
    if not w.size[0] - t.strip_width < t.goal_x < w.size[0]:
        refuse(
            "arena.scene.task.goal_x",
            t.goal_x,
            f"must lie in the obstacle-free goal strip ({w.size[0] - t.strip_width:g}, "
            f"{w.size[0]:g}) of world.size {list(w.size)}",
        )
    spacing = w.size[1] / (r.count + 1)
    if spacing < 2 * r.r_protect:
        refuse(
            "arena.scene.robot.count",
            r.count,
            f"robots {spacing:.2f} m apart along {w.size[1]:g} m, closer than 2 r_protect",
        )


@section_check("expert")
def _check_expert(cfg: DictConfig) -> None:
    e = cfg.expert
    require_positive(cfg, "expert", ("key_dist", "label_dist"))
    require(
        e.lidar_backend in LIDAR_BACKENDS,
        "expert.lidar_backend",
        e.lidar_backend,
        f"must be one of {LIDAR_BACKENDS}",
    )
    require(
        e.label_path in ("taut", "grid"),
        "expert.label_path",
        e.label_path,
        "must be 'taut' or 'grid'",
    )
    require(
        e.straight_label in (-1, 1),
        "expert.straight_label",
        e.straight_label,
        "must be 1 (left) or -1 (right)",
    )
    require(e.snap_cells >= 0, "expert.snap_cells", e.snap_cells, "must be >= 0")


@section_check("data")
def _check_data(cfg: DictConfig) -> None:
    d = cfg.data
    splits = list(d.splits)
    require(
        len(splits) == 3 and all(int(v) == v and v >= 1 for v in splits) and sum(splits) == 5,
        "data.splits",
        splits,
        "must be three positive integers summing to 5 (3:1:1)",
    )
    require(d.split_by in SPLIT_BY, "data.split_by", d.split_by, f"must be one of {SPLIT_BY}")
    for name, entry in d.catalog.items():
        require(
            entry.map_type in MAP_TYPES,
            f"data.catalog.{name}.map_type",
            entry.map_type,
            f"must be one of {MAP_TYPES}",
        )
        require(
            entry.task in TASKS, f"data.catalog.{name}.task", entry.task, f"must be one of {TASKS}"
        )
    for name in d.datasets:
        require(
            name in d.catalog,
            "data.datasets",
            list(d.datasets),
            f"unknown dataset {name!r}; known: {list(d.catalog)}",
        )
    for pool, members in d.pools.items():
        for name in members:
            require(
                name in d.catalog,
                f"data.pools.{pool}",
                list(members),
                f"unknown dataset {name!r}; known: {list(d.catalog)}",
            )
    for key in ("scenes", "snapshots_per_scene", "shards", "batch_size"):
        require(d[key] >= 1, f"data.{key}", d[key], "must be >= 1")
    require(d.scenes >= 5, "data.scenes", d.scenes, "must be >= 5 to split 3:1:1 by map")
    validate_keypoints_cfg(d)


def validate_keypoints_cfg(d: DictConfig) -> None:
    """Refuse bad planner-key-point and DAgger values of the ``data`` section.

    See docs/design.md#planner-key-points and docs/design.md#dagger.
    """
    require(d.keypoints in KEYPOINTS, "data.keypoints", d.keypoints, f"must be one of {KEYPOINTS}")
    require(
        isinstance(d.dagger_rounds, int)
        and not isinstance(d.dagger_rounds, bool)
        and d.dagger_rounds >= 0,
        "data.dagger_rounds",
        d.dagger_rounds,
        "must be an integer >= 0",
    )
    if d.keypoints == "planner":
        require(
            is_number(d.expert_mix) and 0.0 <= d.expert_mix <= 1.0,
            "data.expert_mix",
            d.expert_mix,
            "must be a probability in [0, 1] with data.keypoints=planner",
        )
    for task in TASKS:
        n = d.planner_episodes.get(task)
        require(
            isinstance(n, int) and not isinstance(n, bool) and n >= 1,
            f"data.planner_episodes.{task}",
            n,
            "must be an integer >= 1",
        )
