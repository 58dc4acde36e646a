"""The config's fixed facts: where ``conf/`` is, the value tables, and small lookups.

A leaf module (no giwt imports), so that every module may read these facts, including
the ones the checks call (the registry, the model options, the ablation grid).
"""

from __future__ import annotations

import os
import random
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

#: The Hydra config directory: ``$GIWT_CONF_DIR`` or the repository's ``conf/``.
CONF_DIR = Path(os.environ.get("GIWT_CONF_DIR", Path(__file__).resolve().parents[3] / "conf"))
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
        "giwt_map_cells", lambda r_fov, res: int(round(2 * float(r_fov) / float(res))) + 1
    )


class ConfigError(ValueError):
    """A config value is invalid; the message names the field and the value."""


#: Cells per side of the grid whose index places a neighbour (the paper's 7 x 7 over the
#: deciding robot's goal frame; docs/design.md#communication-graph).
GRID_CELLS = 7

#: What a dataset's 3:1:1 split draws: whole maps (no test map is trained on), or single
#: graphs, so that graphs of one map, often the same robots' views, land in train and test.
SPLIT_BY = ("map", "sample")
#: The model the fusion study compares every other one with (its input, node 0's map, does
#: not depend on r_com or on the neighbours).
FUSION_BASELINE = "cnn"
#: planner.leave_rule: ours (the paper's condition and DistBug's distance condition) first,
#: then the paper's condition alone (docs/design.md#planner-and-rollouts).
LEAVE_RULES = ("distbug", "paper")
#: How the fusion oracle reads a cell that no scan has seen (``fusion.oracle.unknown``).
FUSION_UNKNOWN = ("free", "occupied")

#: Where dataset labels come from: robot redraws (the paper's) or DHbug's own key points.
KEYPOINTS = ("snapshot", "planner")

#: The root sections an arena (Table IV) may override for its scenes.
ARENA_SCENE_SECTIONS = ("world", "robot", "task")


def available(group: str) -> list[str]:
    """The options of a config group: one file each in ``conf/<group>/``."""
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def available_profiles() -> list[str]:
    """The scale profiles: one file each in ``conf/profile/``."""
    return available("profile")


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


def eval_maps(cfg: DictConfig, task: str) -> int:
    """Evaluation maps of one task, from ``eval.maps_per_task``.

    It is one count for every task, or a mapping task -> count (Task I scores one robot a
    map, Task II all of them).
    """
    counts = cfg.eval.maps_per_task
    return int(counts[task]) if OmegaConf.is_dict(counts) else int(counts)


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


def _metres(r: float) -> str:
    """A radius [m] to the centimetre with at least one decimal: 5 -> ``5.0``, 3.75 -> ``3.75``."""
    text = f"{float(r):.2f}".rstrip("0")
    return text + "0" if text.endswith(".") else text


def data_tag(r_fov: float, r_com: float | None = None) -> str:
    """Directory tag of data built at a perception and a communication radius [m].

    ``r_com`` equal to ``r_fov`` (or None, the default that follows it) gives the
    perception tag alone (:func:`fov_tag`, ``r2.5``), any other adds it: ``r2.5c5.0``.
    """
    if r_com is None or abs(float(r_com) - float(r_fov)) < 1e-9:
        return fov_tag(r_fov)
    return f"{fov_tag(r_fov)}c{_metres(r_com)}"


def parse_data_tag(tag: str) -> tuple[float, float | None]:
    """``(r_fov, r_com)`` [m] of a :func:`data_tag`; r_com is None for a perception tag.

    Raises:
        ValueError: not a data tag.
    """
    import re

    match = re.fullmatch(r"r([0-9]+\.[0-9])(?:c([0-9]+\.[0-9]+))?", tag)
    if match is None:
        raise ValueError(f"{tag!r}: not a data tag (r<r_fov> or r<r_fov>c<r_com>)")
    r_fov, r_com = match.groups()
    return float(r_fov), None if r_com is None else float(r_com)


def dataset_spec(cfg: DictConfig, name: str) -> tuple[str, str, int]:
    """Return (map_type, task, number) of a dataset name such as ``ds4``."""
    if name not in cfg.data.catalog:
        raise ConfigError(f"unknown dataset {name!r}; known: {list(cfg.data.catalog)}")
    entry = cfg.data.catalog[name]
    return entry.map_type, entry.task, list(cfg.data.catalog).index(name) + 1
