"""Config composition and validation shared by every stage (docs/design.md#package-layout).

All parameters live in the Hydra configs under ``conf/``. Scripts, the Snakefile and the
tests compose them through :func:`compose_cfg`; apps use ``@hydra.main`` on the same
directory. :func:`validate_cfg` refuses bad values before any heavy work starts.
"""

from __future__ import annotations

import functools
import os
import random
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

#: The Hydra config directory: ``$GIWT_CONF_DIR`` or the repository's ``conf/``.
CONF_DIR = Path(os.environ.get("GIWT_CONF_DIR", Path(__file__).resolve().parents[2] / "conf"))

MAP_TYPES = ("A", "B", "C")
TASKS = ("I", "II")
BETA_VARIANTS = ("paper", "taylor", "geometric", "none")
LIDAR_BACKENDS = ("fast", "pybullet")
TRAIN_DEVICES = ("auto", "cpu", "cuda")
#: Training precisions: bf16 autocast where the device supports it, else fp32.
TRAIN_PRECISIONS = ("fp32", "bf16")
#: Training batches: a fixed node count (bounded CPU heap), or a fixed graph count.
TRAIN_BATCHING = ("nodes", "graphs")
#: Sections that say where files go or how runs are logged, never what a job computes:
#: they are left out of every rule's rerun digest.
BOOKKEEPING_SECTIONS = ("paths", "logger", "hydra", "debug", "local")


if not OmegaConf.has_resolver("giwt_cwd"):
    # paths.root_dir defaults to the working directory (os.getcwd, not $PWD, which a
    # parent process may have left stale).
    OmegaConf.register_new_resolver("giwt_cwd", os.getcwd)
if not OmegaConf.has_resolver("giwt_map_cells"):
    # local maps span [-r_fov, r_fov] at map_resolution: 2 r_fov / res + 1 cells (101 at 2.5 m)
    OmegaConf.register_new_resolver(
        "giwt_map_cells", lambda r_fov, res: int(round(2 * float(r_fov) / float(res))) + 1)


class ConfigError(ValueError):
    """A config value is invalid; the message names the field and the value."""


def compose_cfg(overrides: Sequence[str] = (), validate: bool = True) -> DictConfig:
    """Compose ``conf/config.yaml`` with Hydra override strings, resolve and validate it.

    Args:
        overrides: Hydra overrides, e.g. ``["profile=tiny", "data=ds4"]``.
        validate: run :func:`validate_cfg` on the result.
    """
    import yaml
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException

    overrides = list(overrides)
    profile = _profile_override(overrides)
    if profile is not None and profile not in _available("profile"):
        raise ConfigError(
            f"unknown profile {profile!r}: choose one of {', '.join(_available('profile'))}"
        )
    if GlobalHydra.instance().is_initialized():
        GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = compose(config_name="config", overrides=overrides)
    except (HydraException, ValueError, yaml.YAMLError) as err:  # unknown option, bad syntax, bad YAML
        raise ConfigError(f"invalid config override {overrides}: {err}") from err
    OmegaConf.resolve(cfg)
    if validate:
        validate_cfg(cfg)
    return cfg


def model_conf_value(cfg: DictConfig, model: str, key: str) -> Any:
    """``key`` as ``conf/model/<model>.yaml`` sets it, resolved against the composed ``cfg``.

    For a key the model file sets itself (``giwt_best``'s ``variant_file``) this equals
    ``compose_cfg(overrides + [f"model={model}"]).model[key]`` without a second compose,
    which the workflow's parse, repeated in every SLURM job step, would pay again.

    Raises:
        ConfigError: the model file does not set ``key``.
    """
    path = CONF_DIR / "model" / f"{model}.yaml"
    own = OmegaConf.to_container(OmegaConf.load(path), resolve=False)
    if key not in own:
        raise ConfigError(f"{path} does not set {key!r}")
    probe = OmegaConf.create({**OmegaConf.to_container(cfg, resolve=True), "_probe": own[key]})
    return probe._probe


def _profile_override(overrides: Sequence[str]) -> str | None:
    for item in overrides:
        key, _, value = item.partition("=")
        if key.lstrip("+~") == "profile":
            return value
    return None


def _available(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def _check(ok: bool, field: str, value, why: str) -> None:
    if not ok:
        raise ConfigError(f"config field {field}={value!r}: {why}")


#: Validators by top-level config section (``validate_cfg`` runs those present).
_SECTION_CHECKS: dict[str, Callable[[DictConfig], None]] = {}


def section_check(section: str) -> Callable:
    """Register a validator of one config section (the hook for new sections).

    ``validate_cfg`` calls it with the whole config whenever ``section`` is present.
    """
    def register(fn: Callable[[DictConfig], None]) -> Callable[[DictConfig], None]:
        _SECTION_CHECKS[section] = fn
        return fn
    return register


def validate_cfg(cfg: DictConfig) -> None:
    """Refuse invalid values with a :class:`ConfigError` naming field and value.

    Every section a job reads has a registered check (:func:`section_check`), so a bad
    value fails ``snakemake -n`` at parse time, before any job runs.
    """
    for section, check in _SECTION_CHECKS.items():
        if section in cfg:
            check(cfg)


def _positive(cfg: DictConfig, section: str, keys: Sequence[str]) -> None:
    for key in keys:
        value = cfg[section][key]
        _check(value > 0, f"{section}.{key}", value, "must be > 0")


@section_check("world")
def _check_world(cfg: DictConfig) -> None:
    w = cfg.world
    _check(len(w.size) == 2 and all(v > 0 for v in w.size), "world.size", list(w.size),
           "must be two positive lengths [m]")
    _positive(cfg, "world", ("resolution", "wall_thickness", "box_min", "box_max",
                             "cylinder_min", "cylinder_max", "max_resample"))
    _check(w.cylinder_size in ("diameter", "radius"), "world.cylinder_size", w.cylinder_size,
           "must be 'diameter' or 'radius'")
    _check(0 <= w.min_obstacles <= w.max_obstacles, "world.min_obstacles", w.min_obstacles,
           f"must be in [0, world.max_obstacles={w.max_obstacles}]")
    _check(w.box_min <= w.box_max, "world.box_min", w.box_min,
           f"must be <= world.box_max={w.box_max}")
    _check(w.cylinder_min <= w.cylinder_max, "world.cylinder_min", w.cylinder_min,
           f"must be <= world.cylinder_max={w.cylinder_max}")
    _check(0 <= w.mix_box_prob <= 1, "world.mix_box_prob", w.mix_box_prob, "must be in [0, 1]")


@section_check("robot")
def _check_robot(cfg: DictConfig) -> None:
    r = cfg.robot
    _positive(cfg, "robot", ("radius", "r_protect", "v_max", "w_max", "a_max"))
    _check(r.r_protect >= r.radius, "robot.r_protect", r.r_protect,
           f"must be >= robot.radius={r.radius}")
    _check(r.count >= 1, "robot.count", r.count, "must be >= 1")


@section_check("task")
def _check_task(cfg: DictConfig) -> None:
    t, w = cfg.task, cfg.world
    _positive(cfg, "task", ("min_goal_dist", "strip_width"))
    for key in ("goal_jitter", "snapshot_jitter"):
        _check(t[key] >= 0, f"task.{key}", t[key], "must be >= 0")
    for key in ("column_x", "goal_x"):
        _check(0 < t[key] < w.size[0], f"task.{key}", t[key],
               f"must lie inside the map (0, world.size[0]={w.size[0]})")
    lo_hi = list(t.snapshot_column_x)
    _check(len(lo_hi) == 2 and 0 < lo_hi[0] <= lo_hi[1] < w.size[0], "task.snapshot_column_x",
           lo_hi, f"must be [lo, hi] with 0 < lo <= hi < world.size[0]={w.size[0]}")


@section_check("sensor")
def _check_sensor(cfg: DictConfig) -> None:
    s = cfg.sensor
    _check(s.beams >= 8, "sensor.beams", s.beams, "must be >= 8")
    _check(s.r_fov > 0, "sensor.r_fov", s.r_fov, "must be > 0")
    _check(s.backend in LIDAR_BACKENDS, "sensor.backend", s.backend,
           f"must be one of {LIDAR_BACKENDS}")
    _check(s.map_size % 2 == 1 and s.map_size >= 3, "sensor.map_size", s.map_size,
           "must be odd and >= 3")


@section_check("comm")
def _check_comm(cfg: DictConfig) -> None:
    _check(cfg.comm.r_com > 0, "comm.r_com", cfg.comm.r_com, "must be > 0")


@section_check("ros")
def _check_ros(cfg: DictConfig) -> None:
    r = cfg.ros
    _positive(cfg, "ros", ("stale_after", "lockstep_timeout"))
    for key in ("team_topic", "frame_id"):
        _check(isinstance(r[key], str) and r[key] != "", f"ros.{key}", r[key],
               "must be a non-empty string")
    _check(r.team_topic.startswith("/"), "ros.team_topic", r.team_topic,
           "must be a global topic name (start with '/')")


#: The root sections an arena (Table IV) may override for its scenes.
ARENA_SCENE_SECTIONS = ("world", "robot", "task")


def _fail(field: str, value, why: str) -> None:
    raise ConfigError(f"config field {field}={value!r}: {why}")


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
        _fail("arena.maps", a.maps, "must be a positive integer")
    if not (isinstance(a.seed, int) and a.seed >= 0):
        _fail("arena.seed", a.seed, "must be a non-negative integer")
    policies = list(a.policies)
    if not policies or any(p not in POLICIES for p in policies):
        _fail("arena.policies", policies, f"must be a non-empty list of {', '.join(POLICIES)}")
    for section, values in a.scene.items():
        if section not in ARENA_SCENE_SECTIONS:
            _fail(f"arena.scene.{section}", dict(values), f"only {ARENA_SCENE_SECTIONS} may be set")
        for key in values:
            if key not in cfg[section]:
                _fail(f"arena.scene.{section}.{key}", values[key], f"{section} has no such key")
    m = OmegaConf.merge(cfg, a.scene)
    w, t, r = m.world, m.task, m.robot
    if not (len(w.size) == 2 and all(v > 0 for v in w.size)):
        _fail("arena.scene.world.size", list(w.size), "must be two positive lengths [m]")
    if not 0 <= w.min_obstacles <= w.max_obstacles:
        _fail("arena.scene.world.min_obstacles", [w.min_obstacles, w.max_obstacles],
              "need 0 <= min_obstacles <= max_obstacles")
    if not (isinstance(r.count, int) and r.count >= 1):
        _fail("arena.scene.robot.count", r.count, "must be a positive integer")
    if not 0 < t.column_x < t.strip_width:
        _fail("arena.scene.task.column_x", t.column_x,
              f"must lie in the obstacle-free start strip (0, task.strip_width={t.strip_width})")
    if not w.size[0] - t.strip_width < t.goal_x < w.size[0]:
        _fail("arena.scene.task.goal_x", t.goal_x,
              f"must lie in the obstacle-free goal strip ({w.size[0] - t.strip_width:g}, "
              f"{w.size[0]:g}) of world.size {list(w.size)}")
    spacing = w.size[1] / (r.count + 1)
    if spacing < 2 * r.r_protect:
        _fail("arena.scene.robot.count", r.count,
              f"robots {spacing:.2f} m apart along {w.size[1]:g} m, closer than 2 r_protect")


@section_check("expert")
def _check_expert(cfg: DictConfig) -> None:
    e = cfg.expert
    _positive(cfg, "expert", ("key_dist", "label_dist"))
    _check(e.lidar_backend in LIDAR_BACKENDS, "expert.lidar_backend", e.lidar_backend,
           f"must be one of {LIDAR_BACKENDS}")
    _check(e.label_path in ("taut", "grid"), "expert.label_path", e.label_path,
           "must be 'taut' or 'grid'")
    _check(e.straight_label in (-1, 1), "expert.straight_label", e.straight_label,
           "must be 1 (left) or -1 (right)")
    _check(e.snap_cells >= 0, "expert.snap_cells", e.snap_cells, "must be >= 0")


@section_check("data")
def _check_data(cfg: DictConfig) -> None:
    d = cfg.data
    splits = list(d.splits)
    _check(len(splits) == 3 and all(int(v) == v and v >= 1 for v in splits) and sum(splits) == 5,
           "data.splits", splits, "must be three positive integers summing to 5 (3:1:1)")
    for name, entry in d.catalog.items():
        _check(entry.map_type in MAP_TYPES, f"data.catalog.{name}.map_type", entry.map_type,
               f"must be one of {MAP_TYPES}")
        _check(entry.task in TASKS, f"data.catalog.{name}.task", entry.task,
               f"must be one of {TASKS}")
    for name in d.datasets:
        _check(name in d.catalog, "data.datasets", list(d.datasets),
               f"unknown dataset {name!r}; known: {list(d.catalog)}")
    for pool, members in d.pools.items():
        for name in members:
            _check(name in d.catalog, f"data.pools.{pool}", list(members),
                   f"unknown dataset {name!r}; known: {list(d.catalog)}")
    for key in ("scenes", "snapshots_per_scene", "shards", "batch_size"):
        _check(d[key] >= 1, f"data.{key}", d[key], "must be >= 1")
    _check(d.scenes >= 5, "data.scenes", d.scenes, "must be >= 5 to split 3:1:1 by map")
    validate_keypoints_cfg(d)


# ---------------------------------------------- planner key points and DAgger (data section)
#: Where dataset labels come from: robot redraws (the paper's) or DHbug's own key points.
KEYPOINTS = ("snapshot", "planner")


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def validate_keypoints_cfg(d: DictConfig) -> None:
    """Refuse bad planner-key-point and DAgger values of the ``data`` section.

    See docs/design.md#planner-key-points and docs/design.md#dagger.
    """
    _check(d.keypoints in KEYPOINTS, "data.keypoints", d.keypoints,
           f"must be one of {KEYPOINTS}")
    _check(isinstance(d.dagger_rounds, int) and not isinstance(d.dagger_rounds, bool)
           and d.dagger_rounds >= 0, "data.dagger_rounds", d.dagger_rounds,
           "must be an integer >= 0")
    if d.keypoints == "planner":
        _check(_is_number(d.expert_mix) and 0.0 <= d.expert_mix <= 1.0, "data.expert_mix",
               d.expert_mix, "must be a probability in [0, 1] with data.keypoints=planner")
    for task in TASKS:
        n = d.planner_episodes.get(task)
        _check(isinstance(n, int) and not isinstance(n, bool) and n >= 1,
               f"data.planner_episodes.{task}", n, "must be an integer >= 1")


@section_check("model")
def _check_model(cfg: DictConfig) -> None:
    from giwt.model_options import validate_model_cfg  # self_term, beta, pos_embedding

    validate_model_cfg(cfg.model)
    m = cfg.model
    for key in ("in_channels", "feature_dim", "mapper_hidden"):
        _check(isinstance(m[key], int) and not isinstance(m[key], bool) and m[key] >= 1,
               f"model.{key}", m[key], "must be an integer >= 1")
    widths = list(m.encoder_channels)
    _check(len(widths) == 3 and all(isinstance(w, int) and w >= 1 for w in widths),
           "model.encoder_channels", widths, "must be three integer widths >= 1")


@section_check("trainer")
def _check_trainer(cfg: DictConfig) -> None:
    t = cfg.trainer
    _check(t.max_epochs >= 1, "trainer.max_epochs", t.max_epochs, "must be >= 1")
    _check(t.patience >= 1, "trainer.patience", t.patience, "must be >= 1")
    _check(t.lr > 0, "trainer.lr", t.lr, "must be > 0")
    _check(t.weight_decay >= 0, "trainer.weight_decay", t.weight_decay, "must be >= 0")
    _check(t.device in TRAIN_DEVICES, "trainer.device", t.device,
           f"must be one of {TRAIN_DEVICES}")
    _check(t.threads >= 1, "trainer.threads", t.threads, "must be >= 1")
    _check(t.batching in TRAIN_BATCHING, "trainer.batching", t.batching,
           f"must be one of {TRAIN_BATCHING}")
    _check(t.precision in TRAIN_PRECISIONS, "trainer.precision", t.precision,
           f"must be one of {TRAIN_PRECISIONS}")
    _check(isinstance(t.channels_last, bool), "trainer.channels_last", t.channels_last,
           "must be true or false")
    _check(t.cuda_batch_size is None or (isinstance(t.cuda_batch_size, int)
                                         and t.cuda_batch_size >= 1),
           "trainer.cuda_batch_size", t.cuda_batch_size, "must be null or an integer >= 1")
    seeds = list(t.seeds)
    _check(len(seeds) >= 1 and all(int(v) == v and v >= 0 for v in seeds)
           and len(set(seeds)) == len(seeds), "trainer.seeds", seeds,
           "must be a non-empty list of distinct integers >= 0")
    if "logger" in cfg:
        _check(t.experiment in cfg.logger.experiments, "trainer.experiment", t.experiment,
               f"must be a key of logger.experiments: {list(cfg.logger.experiments)}")


@section_check("planner")
def _check_planner(cfg: DictConfig) -> None:
    pl = cfg.planner
    ranges = [("rate", pl.rate > 0, "> 0"), ("k", pl.k > 0, "> 0"),
              ("theta_0", 0 < pl.theta_0 < 90, "in (0, 90) [deg]"),
              ("theta_1", 0 <= pl.theta_1 < 90, "in [0, 90) [deg]"),
              ("r_goal", pl.r_goal > 0, "> 0"),
              ("v_safe_min", 0 < pl.v_safe_min <= cfg.robot.v_max,
               f"in (0, robot.v_max={cfg.robot.v_max}]"),
              ("follow_dist", pl.follow_dist > 0, "> 0"),
              ("follow_lookahead", pl.follow_lookahead > 0, "> 0"),
              ("w_turn", pl.w_turn > 0, "> 0"), ("leave_margin", pl.leave_margin > 0, "> 0"),
              ("loop_radius", pl.loop_radius > 0, "> 0"),
              ("loop_min_length", pl.loop_min_length >= 0, ">= 0"),
              ("loop_anchor_step", pl.loop_anchor_step > 0, "> 0"),
              ("loop_winding", 180 < pl.loop_winding <= 360, "in (180, 360] [deg]"),
              ("follow_lost_dist", pl.follow_lost_dist > 0, "> 0"),
              ("safety_dist", pl.safety_dist > 0, "> 0"),
              ("goal_fix_tol", pl.goal_fix_tol > 0, "> 0")]
    if "disc_horizon" in pl:  # its own key, split from follow_lost_dist
        ranges.append(("disc_horizon", pl.disc_horizon > 0, "> 0"))
    for name, ok, why in ranges:
        _check(ok, f"planner.{name}", pl[name], f"must be {why}")
    _check(pl.astar_fallback in (-1, 1), "planner.astar_fallback", pl.astar_fallback,
           "must be 1 (left) or -1 (right)")


@section_check("sim")
def _check_sim(cfg: DictConfig) -> None:
    s = cfg.sim
    _check(s.max_time > 0, "sim.max_time", s.max_time, "must be > 0")
    _check(s.dt > 0, "sim.dt", s.dt, "must be > 0")
    if "planner" in cfg:
        ratio = 1.0 / (float(cfg.planner.rate) * float(s.dt))
        ok = round(ratio) >= 1 and abs(ratio - round(ratio)) <= 1e-6
        _check(ok, "sim.dt", s.dt,
               f"must divide the planner period 1/planner.rate={1.0 / cfg.planner.rate} s")


def eval_maps(cfg: DictConfig, task: str) -> int:
    """Evaluation maps of one task, from ``eval.maps_per_task``.

    It is one count for every task, or a mapping task -> count (Task I scores one robot a
    map, Task II all of them).
    """
    counts = cfg.eval.maps_per_task
    return int(counts[task]) if OmegaConf.is_dict(counts) else int(counts)


@section_check("eval")
def _check_eval(cfg: DictConfig) -> None:
    from giwt.registry import policy, policy_names

    e = cfg.eval
    counts = e.maps_per_task
    if OmegaConf.is_dict(counts):
        _check(set(counts) == set(TASKS), "eval.maps_per_task", OmegaConf.to_container(counts),
               f"a per-task mapping must name exactly the tasks {list(TASKS)}")
        fields = {f"eval.maps_per_task.{task}": counts[task] for task in TASKS}
    else:
        fields = {"eval.maps_per_task": counts}
    fields["eval.shards"] = e.shards
    for field, n in fields.items():
        _check(isinstance(n, int) and not isinstance(n, bool) and n >= 1, field, n,
               "must be an integer >= 1")
    _check(e.trajectories >= 0, "eval.trajectories", e.trajectories, "must be >= 0")
    fewest = min(eval_maps(cfg, task) for task in TASKS)
    _check(e.shards <= fewest, "eval.shards", e.shards,
           f"must be <= the fewest evaluation maps of a task ({fewest}, eval.maps_per_task)")
    known = policy_names()
    for name in e.policies:
        _check(name in known, "eval.policies", list(e.policies),
               f"unknown policy {name!r}; known: {list(known)}")
        if name in known and policy(name).source == "dagger":
            _check(cfg.data.dagger_rounds >= 1, "eval.policies", list(e.policies),
                   f"{name!r} rolls out the last DAgger round, but data.dagger_rounds="
                   f"{cfg.data.dagger_rounds}")


@section_check("fov")
def _check_fov(cfg: DictConfig) -> None:
    from giwt.registry import model_names

    f = cfg.fov
    radii = list(f.radii)
    _check(len(radii) >= 1 and all(r > 0 for r in radii), "fov.radii", radii,
           "must be a non-empty list of radii > 0 [m]")
    for name in f.datasets:
        _check(name in cfg.data.catalog, "fov.datasets", list(f.datasets),
               f"unknown dataset {name!r}; known: {list(cfg.data.catalog)}")
    for name in f.models:
        _check(name in model_names(), "fov.models", list(f.models),
               f"unknown model {name!r}; known: {model_names()}")
    _check(f.max_epochs >= 1, "fov.max_epochs", f.max_epochs, "must be >= 1")


@section_check("report")
def _check_report(cfg: DictConfig) -> None:
    from giwt.registry import model_names, policy_names

    r = cfg.report
    for name in r.models:
        _check(name in model_names(), "report.models", list(r.models),
               f"unknown model {name!r}; known: {model_names()}")
    for name in r.trajectory_policies:
        _check(name in cfg.eval.policies, "report.trajectory_policies",
               list(r.trajectory_policies), f"{name!r} is not in eval.policies")
    _check(r.tsne_checkpoint_data in cfg.data.catalog, "report.tsne_checkpoint_data",
           r.tsne_checkpoint_data, f"must be one of {list(cfg.data.catalog)}")
    for key in ("bootstrap", "table3_maps"):
        _check(r[key] >= 1, f"report.{key}", r[key], "must be >= 1")
    for name in r.table3_policies:
        _check(name in policy_names(), "report.table3_policies", list(r.table3_policies),
               f"unknown policy {name!r}; known: {list(policy_names())}")
    _check(r.tsne_samples >= 2, "report.tsne_samples", r.tsne_samples, "must be >= 2")
    _check(r.tsne_perplexity > 0, "report.tsne_perplexity", r.tsne_perplexity, "must be > 0")
    _check(len(r.formats) >= 1 and "pdf" in r.formats, "report.formats", list(r.formats),
           "must include pdf (the paper includes the PDFs)")
    a = r.ablation
    _check(a.data in cfg.data.catalog, "report.ablation.data", a.data,
           f"must be one of {list(cfg.data.catalog)}")
    _check(len(a.seeds) >= 1 and all(isinstance(s, int) for s in a.seeds),
           "report.ablation.seeds", list(a.seeds), "must be a non-empty list of integer seeds")
    from giwt.report.ablation import ablation_grid

    ablation_grid(cfg)  # names a bad axis or value


@section_check("logger")
def _check_logger(cfg: DictConfig) -> None:
    for key in ("enabled", "defer"):
        _check(isinstance(cfg.logger[key], bool), f"logger.{key}", cfg.logger[key],
               "must be true or false")


@section_check("profile")
def _check_profile(cfg: DictConfig) -> None:
    _check(cfg.profile in available_profiles(), "profile", cfg.profile,
           f"must be one of {available_profiles()} (conf/profile/)")


def available_profiles() -> list[str]:
    """The scale profiles: one file each in ``conf/profile/``."""
    return _available("profile")


def reads(*keys: str) -> Callable:
    """Declare the config sections (``world``) or dotted keys (``data.scenes``) that a
    pipeline entry point reads: its rule's rerun digest is built from them.

    The declaration lives next to the function, as ``fn.config_reads``; leave out only the
    bookkeeping sections (:data:`BOOKKEEPING_SECTIONS`), which never change a result.
    """
    for key in keys:
        if key.partition(".")[0] in BOOKKEEPING_SECTIONS:
            raise ValueError(f"reads({key!r}): {BOOKKEEPING_SECTIONS} are bookkeeping, not reads")

    def mark(fn: Callable) -> Callable:
        fn.config_reads = tuple(keys)
        return fn
    return mark


def _module_source(module: str) -> Path:
    """The source file of ``module`` (``giwt.train.loop``), found without importing it."""
    import importlib.util

    top, *rest = module.split(".")
    spec = importlib.util.find_spec(top)
    if spec is None or spec.origin is None:
        raise ConfigError(f"entry point module {module}: no such module")
    path = Path(spec.origin)
    if rest:
        base = Path(next(iter(spec.submodule_search_locations))).joinpath(*rest)
        path = base / "__init__.py" if base.is_dir() else base.with_suffix(".py")
    if not path.is_file():
        raise ConfigError(f"entry point module {module}: no source file {path}")
    return path


@functools.lru_cache(maxsize=None)
def _module_tree(module: str):
    """The parsed source of ``module`` (an ``ast.Module``), parsed once."""
    import ast

    path = _module_source(module)
    return ast.parse(path.read_text(), filename=str(path))


@functools.lru_cache(maxsize=None)
def _module_names(module: str) -> dict:
    """The module-level ``NAME = ...`` statements and ``from giwt... import NAME`` sources of
    a module, from its source (the names a ``@reads`` declaration may use)."""
    import ast

    tree = _module_tree(module)
    names: dict = {}
    for node in tree.body:
        if isinstance(node, ast.Assign):
            for target in node.targets:
                if isinstance(target, ast.Name):
                    names[target.id] = node.value
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and node.value:
            names[node.target.id] = node.value
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for alias in node.names:
                names[alias.asname or alias.name] = (node.module, alias.name)
    return names


def _static_value(module: str, node, seen: frozenset = frozenset()):
    """The value of expression ``node`` of ``module``, its names resolved from the sources
    (our own code, never data) and evaluated with no builtins."""
    import ast

    namespace = {}
    defs = _module_names(module)
    for name in {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}:
        if (module, name) in seen or name not in defs:
            continue  # a comprehension's own variable
        source = defs[name]
        if isinstance(source, tuple):
            namespace[name] = _static_value(source[0], _name_node(source[0], source[1]),
                                            seen | {(module, name)})
        else:
            namespace[name] = _static_value(module, source, seen | {(module, name)})
    code = compile(ast.Expression(body=node), f"<{module}>", "eval")
    return eval(code, {"__builtins__": {}}, namespace)  # noqa: S307 - repo source, no builtins


def _name_node(module: str, name: str):
    """The expression assigned to module-level ``name`` in ``module``'s source."""
    source = _module_names(module).get(name)
    if source is None:
        raise ConfigError(f"{module} has no module-level {name}")
    if isinstance(source, tuple):
        return _name_node(*source)
    return source


@functools.lru_cache(maxsize=None)
def declared_reads(entry: str) -> tuple[str, ...]:
    """The config keys an entry point ``module:function`` declares it reads.

    Read from the ``@reads(...)`` decorator in the module's source, not by importing the
    module, so that parsing the workflow (once per job on a cluster) never imports torch; the
    test suite checks that this agrees with the imported function's ``config_reads``.

    Raises:
        ConfigError: no such function, or no ``@reads`` declaration.
    """
    import ast

    module, _, name = entry.partition(":")
    for node in _module_tree(module).body:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.name == name:
            break
    else:
        raise ConfigError(f"entry point {entry}: {_module_source(module)} defines no function "
                          f"{name}")
    for deco in node.decorator_list:
        func = deco.func if isinstance(deco, ast.Call) else None
        if (isinstance(func, ast.Name) and func.id == "reads") or (
                isinstance(func, ast.Attribute) and func.attr == "reads"):
            args = ast.Tuple(elts=list(deco.args), ctx=ast.Load())
            return tuple(_static_value(module, ast.fix_missing_locations(args)))
    raise ConfigError(f"entry point {entry} declares no config reads (giwt.config.reads)")


def config_digest(cfg: DictConfig, keys: Sequence[str],
                  replace: dict[str, object] | None = None) -> str:
    """A digest of the resolved values of ``keys`` in ``cfg`` (``replace`` sets dotted
    keys first, as a rule's own overrides do): it changes exactly when one of them does.

    Raises:
        ConfigError: a key that is not in the config.
    """
    import hashlib
    import json

    values = {}
    for key in keys:
        if OmegaConf.select(cfg, key, default=_MISSING) is _MISSING:
            raise ConfigError(f"declared config read {key!r} is not in the config")
        v = OmegaConf.select(cfg, key)
        values[key] = OmegaConf.to_container(v, resolve=True) if OmegaConf.is_config(v) else v
    for key, v in (replace or {}).items():
        head, _, rest = key.partition(".")
        if key in values:
            values[key] = v
        elif head in values and isinstance(values[head], dict):
            node = values[head]
            *path, leaf = rest.split(".")
            for part in path:
                node = node[part]
            node[leaf] = v
    blob = json.dumps(values, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


_MISSING = object()


def seed_everything(seed: int) -> None:
    """Seed python, numpy and (when imported) torch."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    try:
        import torch
    except ImportError:  # pragma: no cover
        return
    torch.manual_seed(seed)


def fov_tag(r_fov: float) -> str:
    """Directory tag of a perception radius, e.g. 2.5 -> ``r2.5``."""
    return f"r{float(r_fov):.1f}"


def dataset_spec(cfg: DictConfig, name: str) -> tuple[str, str, int]:
    """Return (map_type, task, number) of a dataset name such as ``ds4``."""
    if name not in cfg.data.catalog:
        raise ConfigError(f"unknown dataset {name!r}; known: {list(cfg.data.catalog)}")
    entry = cfg.data.catalog[name]
    return entry.map_type, entry.task, list(cfg.data.catalog).index(name) + 1


@functools.lru_cache(maxsize=1)
def default_cfg() -> DictConfig:
    """The repository's default config, composed once and read-only: the one convenience
    for interactive use, demos and tests. Pipeline functions take ``cfg`` and never fall
    back to it."""
    cfg = compose_cfg()
    OmegaConf.set_readonly(cfg, True)
    return cfg


def script_config(smk) -> DictConfig:
    """Set up a Snakemake script: stderr and logging to its log, then the config.

    ``smk`` is the ``snakemake`` object; the config comes from ``smk.params.overrides``.
    """
    import logging
    import sys

    if smk.log:
        sys.stderr = open(smk.log[0], "w", buffering=1)  # noqa: SIM115 (lives with the job)
    logging.basicConfig(stream=sys.stderr, level=logging.INFO,
                        format="%(asctime)s %(name)s %(levelname)s: %(message)s", force=True)
    overrides = list(getattr(smk.params, "overrides", []))
    logging.getLogger("giwt").info("overrides: %s", overrides)
    return compose_cfg(overrides)
