"""The Table IV arena: a simulated analogue of the paper's physical test.

See docs/design.md#experiments-and-outputs.

The paper's five robots crossed an 8 m x 10 m field on 10 random maps, each with a 2.5 m
lidar. Here the arena maps are Task II scenes of :func:`giwt.world.generate_scene` built
from the root config with ``arena.scene`` merged over it (world size, obstacle count,
robot count, start column and goal line), map types A, B, C in turn as the evaluation
maps, seeds ``arena.seed + k``. Each policy of ``arena.policies`` runs on every map with
all robots moving, through the evaluation's own :func:`giwt.sim.evaluate.run_shard`, so
the episode records are those of Tables II and III.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path

from omegaconf import DictConfig, OmegaConf, open_dict

from giwt.config import reads
from giwt.tracking import tracked_call
from giwt.utils import atomic_dir
from giwt.world import generate_scene
from giwt.world.scene import scene_files

log = logging.getLogger(__name__)

#: The arena task: a traversal, robots in a column on one side and goals across.
TASK = "II"


def arena_cfg(cfg: DictConfig) -> DictConfig:
    """The root config with ``arena.scene`` merged over it: the arena's own world.

    Every arena map of a policy runs in one job (``eval.shards`` = 1), which
    :func:`giwt.sim.evaluate.run_shard` reads.
    """
    out = OmegaConf.merge(cfg, cfg.arena.scene)
    with open_dict(out):
        out.eval.shards = 1
    return out


def arena_scene_seed(cfg: DictConfig, index: int) -> int:
    """Seed of arena map ``index``: ``arena.seed + index`` (disjoint from data and eval)."""
    return int(cfg.arena.seed) + int(index)


def generate_arena_scenes(cfg: DictConfig, out_dir: str | Path) -> list[Path]:
    """Write the ``arena.maps`` arena scenes as ``scene_<k>.json`` (map types A, B, C in turn)."""
    from giwt.sim.evaluate import eval_map_type

    acfg = arena_cfg(cfg)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for k in range(int(cfg.arena.maps)):
        scene = generate_scene(eval_map_type(k), TASK, arena_scene_seed(cfg, k), acfg)
        path = out_dir / f"scene_{k:05d}.json"
        scene.save(path)
        paths.append(path)
    log.info(
        "arena: %d scenes of %s m with %d robots in %s",
        len(paths),
        list(acfg.world.size),
        int(acfg.robot.count),
        out_dir,
    )
    return paths


@reads("world", "robot", "task", "arena.maps", "arena.seed", "arena.scene")
def generate_arena_scenes_atomic(cfg: DictConfig, out_dir: str | Path) -> int:
    """:func:`generate_arena_scenes` into a temporary directory renamed at the end."""
    with atomic_dir(out_dir) as tmp:
        n = len(generate_arena_scenes(cfg, tmp))
    return n


def run_arena(
    cfg: DictConfig,
    policy: str,
    scenes_dir: str | Path,
    checkpoint: str | None = None,
    trajectories: int = 0,
) -> dict:
    """Roll ``policy`` out on every arena map, all robots moving (Task II).

    Returns:
        :func:`giwt.sim.evaluate.run_shard`'s result: ``episodes`` (one record per map,
        with every robot's arrival and path length), ``trajectories`` and ``seconds``.
    """
    from giwt.sim.evaluate import run_shard

    if not scene_files(scenes_dir):
        raise FileNotFoundError(f"{scenes_dir}: no arena scene_*.json files")
    return run_shard(arena_cfg(cfg), TASK, policy, 0, scenes_dir, checkpoint, trajectories)


def _arena_metrics(result: dict) -> dict[str, float]:
    """The metrics of an arena run: maps, the robots' arrival share, their mean path length
    over arrivals and seconds; none without episodes.
    """
    if not result["episodes"]:
        return {}
    reached = [r for e in result["episodes"] for r in e["moving_reached"]]
    lengths = [
        length
        for e in result["episodes"]
        for length, r in zip(e["moving_lengths"], e["moving_reached"], strict=True)
        if r
    ]
    return {
        "maps": len(result["episodes"]),
        "arrived": sum(reached) / len(reached),
        "apl_robots": sum(lengths) / len(lengths) if lengths else 0.0,
        "seconds": result["seconds"],
    }


@reads(
    "planner",
    "sim",
    "sensor",
    "comm",
    "robot",
    "world",
    "expert",
    "task",
    "arena.scene",
    "eval.trajectories",
    "trainer.device",
    "trainer.threads",
)
def run_arena_tracked(
    cfg: DictConfig,
    policy: str,
    scenes_dir: str | Path,
    episodes_path: str | Path,
    trajectories_path: str | Path,
    checkpoint: str | None = None,
) -> dict:
    """:func:`run_arena` as an MLflow run of the eval experiment; writes both outputs."""
    from giwt.sim.evaluate import MODEL_POLICIES, write_shard

    params: Mapping = {
        "policy": policy,
        "checkpoint": checkpoint or "",
        "arena": OmegaConf.to_container(cfg.arena, resolve=True),
        "sim": dict(cfg.sim),
        "planner": dict(cfg.planner),
    }
    tags = {
        "arena": "true",
        "task": TASK,
        "policy": policy,
        "model": policy if policy in MODEL_POLICIES else "none",
    }

    def call() -> dict:
        result = run_arena(
            cfg, policy, scenes_dir, checkpoint, trajectories=int(cfg.eval.trajectories)
        )
        write_shard(result, episodes_path, trajectories_path)
        return result

    return tracked_call(cfg, "eval", f"arena-{policy}", params, tags, call, _arena_metrics)
