"""Rollout evaluation: evaluation maps, sharded episodes, metrics with bootstrap CIs.

See docs/design.md#planner-and-rollouts.

Evaluation maps are new: seeds disjoint from every training set, map types A, B, C in
turn. Each episode is summarised by its observed robot: reached, path length, time and
its key-point decisions with the expert label at the same pose.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig
from tqdm import tqdm

from giwt.config import eval_maps, reads
from giwt.registry import model_policies
from giwt.tracking import tracked_call
from giwt.utils import atomic_dir, write_text
from giwt.world import Scene, generate_scene
from giwt.world.scene import scene_files

log = logging.getLogger(__name__)

TASK_NUMBER = {"I": 1, "II": 2}
MODEL_POLICIES = model_policies()


def eval_scene_seed(cfg: DictConfig, task: str, index: int) -> int:
    """Seed of evaluation map ``index`` of a task: above every training seed range."""
    return int(cfg.eval.seed) + 1_000_000 * TASK_NUMBER[task] + int(index)


def eval_map_type(index: int) -> str:
    """Map types drawn evenly: A, B, C, A, B, C, ..."""
    return "ABC"[index % 3]


def generate_eval_scenes(cfg: DictConfig, task: str, out_dir: str | Path) -> list[Path]:
    """Write the evaluation scenes of a task (its count in ``eval.maps_per_task``)."""
    out_dir = Path(out_dir)
    paths = []
    for k in tqdm(range(eval_maps(cfg, task)), desc=f"eval scenes {task}", mininterval=2):
        scene = generate_scene(eval_map_type(k), task, eval_scene_seed(cfg, task, k), cfg)
        path = out_dir / f"scene_{k:05d}.json"
        scene.save(path)
        paths.append(path)
    return paths


# evaluation maps: generate_scene per map (world, robot, task) and the eval seeds
@reads("world", "robot", "task", "eval.maps_per_task", "eval.seed")
def generate_eval_scenes_atomic(cfg: DictConfig, task: str, out_dir: str | Path) -> int:
    """:func:`generate_eval_scenes` into a temporary directory renamed at the end."""
    with atomic_dir(out_dir) as tmp:
        n = len(generate_eval_scenes(cfg, task, tmp))
    return n


def observed_robot(index: int, count: int) -> int:
    """The robot whose metrics an episode reports: robots take turns across maps."""
    return index % count


def run_shard(
    cfg: DictConfig,
    task: str,
    policy: str,
    shard: int,
    scenes_dir: str | Path,
    checkpoint: str | None = None,
    trajectories: int = 0,
) -> dict:
    """Run one policy on the shard's evaluation maps; returns episodes and a few trajectories."""
    from giwt.sim import run_episode

    mine = list(scene_files(scenes_dir).items())[shard :: int(cfg.eval.shards)]
    episodes, kept = [], []
    t0 = time.perf_counter()
    for index, path in tqdm(mine, desc=f"rollouts {task} {policy} {shard}", mininterval=2):
        scene = Scene.load(path)
        obs = observed_robot(index, len(scene.robots))
        result = run_episode(
            scene,
            policy=policy,
            moving="observed" if task == "I" else "all",
            observed=obs,
            max_time=float(cfg.sim.max_time),
            seed=index,
            checkpoint=checkpoint,
            cfg=cfg,
        )
        robot = result.robots[obs]
        decisions = [
            {"choice": int(d["choice"]), "expert": int(d["expert"])} for d in robot.decisions
        ]
        episodes.append(
            {
                "task": task,
                "policy": policy,
                "scene": index,
                "map_type": scene.map_type,
                "seed": scene.seed,
                "observed": obs,
                "reached": bool(robot.reached),
                "unreachable": bool(robot.unreachable),
                "path_length": float(robot.path_length),
                "time": float(robot.time),
                "collisions": int(result.collisions),
                "sim_time": float(result.sim_time),
                "decisions": decisions,
                "moving_reached": [bool(r.reached) for r in result.robots],
                "moving_lengths": [float(r.path_length) for r in result.robots],
            }
        )
        if len(kept) < trajectories:
            kept.append(
                {"scene": index, "observed": obs, "policy": policy, "result": result.to_dict()}
            )
    return {"episodes": episodes, "trajectories": kept, "seconds": time.perf_counter() - t0}


def write_shard(result: dict, episodes_path: str | Path, trajectories_path: str | Path) -> None:
    """Episodes as JSON lines and the kept trajectories as JSON, atomically."""
    write_text(
        episodes_path, "".join(json.dumps(e, sort_keys=True) + "\n" for e in result["episodes"])
    )
    write_text(trajectories_path, json.dumps(result["trajectories"]))


def read_episodes(files: Iterable[str | Path]) -> pd.DataFrame:
    """All episodes of the given JSON-lines files."""
    rows = [json.loads(line) for f in files for line in Path(f).read_text().splitlines() if line]
    if not rows:
        raise ValueError("no episodes in the given rollout files")
    return pd.DataFrame(rows)


def add_flowtime(df: pd.DataFrame) -> pd.DataFrame:
    """FT = (l - l*) / l*, l* the shortest path any policy produced on that episode."""
    df = df.copy()
    ok = df[df.reached]
    best = ok.groupby(["task", "scene"]).path_length.min().rename("l_star")
    df = df.join(best, on=["task", "scene"])
    df["ft"] = np.where(df.reached, (df.path_length - df.l_star) / df.l_star, np.nan)
    solved_by_all = df.groupby(["task", "scene"]).reached.transform("all")
    df["solved_by_all"] = solved_by_all
    return df


def _episode_counts(g: pd.DataFrame) -> dict:
    """The counts beside a group's metrics: decisions, episodes and collisions."""
    return {
        "decisions": float(sum(len(ds) for ds in g.decisions)),
        "episodes": float(len(g)),
        "collisions": float(g.collisions.sum()),
    }


#: the interval columns of :func:`policy_metrics`, in order
_INTERVAL_METRICS = ("acc", "apl", "apl_common", "sr", "ft")


def _episode_sums(g: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Per-episode numerators and counts (5, E) of acc, APL, common APL, SR and FT.

    Each metric is the ratio of their sums over any set of episodes.
    """
    scored = [[d["choice"] == d["expert"] for d in ds if d["expert"] != 0] for ds in g.decisions]
    reached = g.reached.to_numpy(dtype=bool)
    common = g.solved_by_all.to_numpy(dtype=bool)
    length = g.path_length.to_numpy(dtype=np.float64)
    ft = g.ft.to_numpy(dtype=np.float64)
    num = np.stack(
        [
            [sum(s) for s in scored],
            np.where(reached, length, 0.0),
            np.where(common, length, 0.0),
            reached,
            np.where(reached, ft, 0.0),
        ]
    )
    den = np.stack([[len(s) for s in scored], reached, common, np.ones(len(g)), reached])
    return num.astype(np.float64), den.astype(np.float64)


def policy_metrics(df: pd.DataFrame, n_boot: int = 1000, seed: int = 0) -> pd.DataFrame:
    """Acc, APL, APL on commonly solved episodes, SR and FT per task and policy, each
    with a 95 % percentile bootstrap interval over episodes (resampled by scene).

    Every (task, policy) group draws from a generator of its own, seeded by ``seed`` alone,
    over its episodes in scene order: policies on the same maps resample the same maps, and
    no row's interval depends on which or how many other rows there are. One draw serves
    all five metrics (:func:`giwt.stats.ratio_intervals`).
    """
    from giwt.stats import ratio_intervals

    df = add_flowtime(df)
    rows = []
    for (task, policy), g in df.groupby(["task", "policy"], sort=False):
        g = g.sort_values("scene", kind="stable").reset_index(drop=True)
        intervals = ratio_intervals(*_episode_sums(g), n_boot=n_boot, seed=seed)
        row = {"task": task, "policy": policy}
        row.update(
            {
                key: interval.estimate
                for key, interval in zip(_INTERVAL_METRICS, intervals, strict=True)
            }
        )
        row.update(_episode_counts(g))
        for key, interval in zip(_INTERVAL_METRICS, intervals, strict=True):
            row[f"{key}_lo"], row[f"{key}_hi"] = interval.lo, interval.hi
        rows.append(row)
    return pd.DataFrame(rows)


def _shard_metrics(result: dict) -> dict[str, float]:
    """The metrics of a rollout run: episodes, SR, APL, decision accuracy, collisions and
    seconds; none for a shard without episodes.
    """
    if not result["episodes"]:
        return {}
    df = pd.DataFrame(result["episodes"])
    choices = [d for ds in df.decisions for d in ds]
    return {
        "episodes": len(df),
        "sr": float(df.reached.mean()),
        "apl": float(df[df.reached].path_length.mean()) if df.reached.any() else 0.0,
        "acc": float(np.mean([d["choice"] == d["expert"] for d in choices])) if choices else 0.0,
        "collisions": float(df.collisions.sum()),
        "seconds": result["seconds"],
    }


# every decision is labelled through the expert (expert.label_dist, world.resolution);
# policies, bootstrap and table sizes are not read by an episode
@reads(
    "planner",
    "sim",
    "sensor",
    "comm",
    "robot",
    "world",
    "expert",
    "trainer.device",
    "trainer.threads",
    "eval.shards",
    "eval.trajectories",
)
def run_shard_tracked(
    cfg: DictConfig,
    task: str,
    policy: str,
    shard: int,
    scenes_dir: str | Path,
    episodes_path: str | Path,
    trajectories_path: str | Path,
    checkpoint: str | None = None,
) -> dict:
    """:func:`run_shard` as an MLflow run of the eval experiment; writes both outputs."""
    params = {
        "task": task,
        "policy": policy,
        "shard": shard,
        "checkpoint": checkpoint or "",
        "sim": dict(cfg.sim),
        "planner": dict(cfg.planner),
        "eval": dict(cfg.eval),
    }

    def call() -> dict:
        result = run_shard(
            cfg,
            task,
            policy,
            shard,
            scenes_dir,
            checkpoint,
            trajectories=int(cfg.eval.trajectories) if shard == 0 else 0,
        )
        write_shard(result, episodes_path, trajectories_path)
        return result

    return tracked_call(
        cfg,
        "eval",
        f"rollout-{task}-{policy}-{shard}",
        params,
        {
            "task": task,
            "policy": policy,
            "shard": shard,
            "model": policy if policy in MODEL_POLICIES else "none",
        },
        call,
        metrics=_shard_metrics,
    )
