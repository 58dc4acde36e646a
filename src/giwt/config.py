"""Config composition and validation shared by every stage (SPEC 0, STYLE 6).

All parameters live in the Hydra configs under ``conf/``. Scripts, the Snakefile and the
tests compose them through :func:`compose_cfg`; apps use ``@hydra.main`` on the same
directory. :func:`validate_cfg` refuses bad values before any heavy work starts.
"""

from __future__ import annotations

import functools
import os
import random
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

#: The Hydra config directory: ``$GIWT_CONF_DIR`` or the repository's ``conf/``.
CONF_DIR = Path(os.environ.get("GIWT_CONF_DIR", Path(__file__).resolve().parents[2] / "conf"))

MAP_TYPES = ("A", "B", "C")
TASKS = ("I", "II")
BETA_VARIANTS = ("paper", "taylor", "geometric", "none")
PROFILES = ("tiny", "quick", "paper")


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
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    import yaml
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


def validate_cfg(cfg: DictConfig) -> None:
    """Refuse invalid values with a :class:`ConfigError` naming field and value."""
    w, r, s, d = cfg.world, cfg.robot, cfg.sensor, cfg.data
    _check(len(w.size) == 2 and all(v > 0 for v in w.size), "world.size", list(w.size),
           "must be two positive lengths [m]")
    _check(w.resolution > 0, "world.resolution", w.resolution, "must be > 0")
    _check(w.cylinder_size in ("diameter", "radius"), "world.cylinder_size", w.cylinder_size,
           "must be 'diameter' or 'radius' (SPEC D1)")
    _check(0 <= w.min_obstacles <= w.max_obstacles, "world.min_obstacles", w.min_obstacles,
           f"must be in [0, world.max_obstacles={w.max_obstacles}]")
    for key in ("box_min", "box_max", "cylinder_min", "cylinder_max"):
        _check(w[key] > 0, f"world.{key}", w[key], "must be > 0")
    for key in ("radius", "r_protect", "v_max", "w_max", "a_max"):
        _check(r[key] > 0, f"robot.{key}", r[key], "must be > 0")
    _check(r.r_protect >= r.radius, "robot.r_protect", r.r_protect,
           f"must be >= robot.radius={r.radius}")
    _check(r.count >= 1, "robot.count", r.count, "must be >= 1")
    _check(s.beams >= 8, "sensor.beams", s.beams, "must be >= 8")
    _check(s.r_fov > 0, "sensor.r_fov", s.r_fov, "must be > 0")
    _check(s.backend in ("fast", "pybullet"), "sensor.backend", s.backend,
           "must be 'fast' or 'pybullet'")
    _check(s.map_size % 2 == 1 and s.map_size >= 3, "sensor.map_size", s.map_size,
           "must be odd and >= 3")
    _check(cfg.comm.r_com > 0, "comm.r_com", cfg.comm.r_com, "must be > 0")
    for key in ("key_dist", "label_dist"):
        _check(cfg.expert[key] > 0, f"expert.{key}", cfg.expert[key], "must be > 0")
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
    for key in ("scenes", "snapshots_per_scene", "shards", "batch_size"):
        _check(d[key] >= 1, f"data.{key}", d[key], "must be >= 1")
    _check(d.scenes >= 5, "data.scenes", d.scenes, "must be >= 5 to split 3:1:1 by map")
    if "model" in cfg:
        _check(cfg.model.beta in BETA_VARIANTS, "model.beta", cfg.model.beta,
               f"must be one of {BETA_VARIANTS} (SPEC D9)")
    if "profile" in cfg:
        _check(cfg.profile in PROFILES, "profile", cfg.profile, f"must be one of {PROFILES}")
    validate_keypoints_cfg(d)


# ---------------------------------------------------------------- SPEC D12-D13 (issue 10)
#: Where dataset labels come from: robot redraws (the paper's) or DHbug's own key points.
KEYPOINTS = ("snapshot", "planner")


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def validate_keypoints_cfg(d: DictConfig) -> None:
    """Refuse bad planner-key-point and DAgger values of the ``data`` section (SPEC D12, D13)."""
    _check(d.keypoints in KEYPOINTS, "data.keypoints", d.keypoints,
           f"must be one of {KEYPOINTS} (SPEC D12)")
    _check(isinstance(d.dagger_rounds, int) and not isinstance(d.dagger_rounds, bool)
           and d.dagger_rounds >= 0, "data.dagger_rounds", d.dagger_rounds,
           "must be an integer >= 0 (SPEC D13)")
    if d.keypoints == "planner":
        _check(_is_number(d.expert_mix) and 0.0 <= d.expert_mix <= 1.0, "data.expert_mix",
               d.expert_mix, "must be a probability in [0, 1] with data.keypoints=planner "
               "(SPEC D12)")
    for task in TASKS:
        n = d.planner_episodes.get(task)
        _check(isinstance(n, int) and not isinstance(n, bool) and n >= 1,
               f"data.planner_episodes.{task}", n, "must be an integer >= 1 (SPEC D12)")


def seed_everything(seed: int) -> None:
    """Seed python, numpy and (when imported) torch (STYLE 10)."""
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
    """The repository's default config, composed once (read-only use)."""
    cfg = compose_cfg()
    OmegaConf.set_readonly(cfg, True)
    return cfg


def script_config(smk) -> DictConfig:
    """Set up a Snakemake script (STYLE 5): stderr and logging to its log, then the config.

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
