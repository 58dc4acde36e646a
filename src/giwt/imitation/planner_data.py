"""Datasets labelled at the planner's own key points, sharded like the snapshots.

See docs/design.md#planner-key-points.

``data.keypoints: planner`` runs DHbug episodes on a dataset's maps with an exploration turn
policy (the expert's turn with probability ``data.expert_mix``, a fair coin otherwise) and
stores, at every key point that DHbug itself declares, the star graph a live policy builds
there and the A* label from that pose (:mod:`giwt.imitation.recording`).

Episodes of one map: episode 0 keeps the map's own robots, episode e >= 1 redraws them as the
snapshots do (docs/design.md#robot-redraws); ``data.planner_episodes[task]`` of them. Task I
moves one robot, chosen by the episode's seeded generator, Task II moves all. The store rows
reuse the snapshot columns: ``snapshot`` holds the episode and ``robot`` the deciding robot,
and rows keep their decision order, so ``merge_shards`` splits them 3:1:1 by map unchanged
(docs/design.md#splits-by-map).
Per-map counts (decisions, first and later ones) ride in the shard's side JSON and end up in
the manifest.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from giwt.config import dataset_spec, reads
from giwt.data.generate import (
    SPLITS,
    data_params,
    merge_shards,
    scene_files,
    split_of_scenes,
    store_attrs,
)
from giwt.imitation.recording import ExpertMixTurn, LabelCache, RecordingTurn
from giwt.planner.policies import TurnPolicy
from giwt.tracking import numeric_values, tracked_call
from giwt.utils import write_json
from giwt.world import Scene, SceneParams, occupancy_grid
from giwt.world.generate import free_components, redraw_robots

log = logging.getLogger(__name__)

#: Config values :func:`generate_planner_shard` reads (its rule's digest;
#: docs/design.md#planner-key-points).
PLANNER_SECTIONS = (
    "world",
    "robot",
    "task",
    "sensor",
    "comm",
    "expert",
    "planner",
    "sim",
    "data.keypoints",
    "data.expert_mix",
    "data.planner_episodes",
    "data.scenes",
    "data.shards",
    "data.seed",
)
#: Config values :func:`merge_planner_shards` reads (its rule's digest).
PLANNER_MERGE_SECTIONS = (
    "data.splits",
    "data.seed",
    "data.scenes",
    "data.shards",
    "data.expert_mix",
    "data.planner_episodes",
)
#: Seed tags of the two kinds of rollouts, so that they draw different robots.
EXPLORE_TAG, DAGGER_TAG = 12, 13  # seed tags of the exploration and DAgger rollouts


@dataclass
class RecordedEpisode:
    """One recorded episode of a map: its robots, the moving robot(s) and the records."""

    episode: int
    scene: Scene
    observed: int
    recorder: RecordingTurn
    result: object


def moving_of(task: str) -> str:
    """``run_episode``'s ``moving`` for a task: Task I one robot, Task II all.

    See docs/design.md#planner-and-rollouts.
    """
    return "observed" if task == "I" else "all"


def record_map(
    scene: Scene,
    episodes: int,
    cfg: DictConfig,
    key: tuple[int, ...],
    make_inner: Callable[[LabelCache, int], TurnPolicy],
) -> Iterator[RecordedEpisode]:
    """Roll ``episodes`` recorded episodes out on one map.

    Args:
        scene: the map with its own robots (episode 0); later episodes redraw them
            (docs/design.md#robot-redraws).
        episodes: how many episodes.
        cfg: composed config.
        key: seed tags after the map's seed (e.g. ``(EXPLORE_TAG,)``); episode e draws its
            robots and its moving robot from ``default_rng([scene.seed, *key, e])``.
        make_inner: (oracle, episode) -> the executed turn policy of that episode.

    Yields:
        One :class:`RecordedEpisode` per episode that has robots.
    """
    from giwt.sim.episode import run_episode

    p = SceneParams.from_cfg(cfg)
    components = None
    for e in range(int(episodes)):
        rng = np.random.default_rng([int(scene.seed), *key, e])
        snap = scene
        if e > 0:
            if components is None:
                components = free_components(~occupancy_grid(scene, p.resolution, p.r_protect))
            snap = redraw_robots(scene, rng, p, components)
        if not snap.robots:
            continue
        observed = int(rng.integers(len(snap.robots))) if scene.task == "I" else 0
        oracle = LabelCache(snap, cfg)
        recorder = RecordingTurn(make_inner(oracle, e), oracle, cfg)
        result = run_episode(
            snap, recorder, moving=moving_of(scene.task), observed=observed, cfg=cfg
        )
        yield RecordedEpisode(e, snap, observed, recorder, result)


def append_records(store, ep: RecordedEpisode, scene_index: int) -> dict:
    """Append an episode's labelled key points to ``store``; returns its counts."""
    recs = ep.recorder.records
    for r in recs:
        store.append(
            r.graph,
            y=0 if r.label > 0 else 1,
            path_length=r.path_length,
            scene_seed=ep.scene.seed,
            scene_index=scene_index,
            snapshot=ep.episode,
            robot=r.robot,
            pos=r.pose[:2],
            goal=r.goal,
        )
    return {
        "episodes": 1,
        "decisions": int(sum(ep.recorder.decisions.values())),
        "labelled": len(recs),
        "first": sum(r.order == 0 for r in recs),
        "agree": sum(r.choice == r.label for r in recs),
        "reached": sum(int(rb.reached) for rb in ep.result.robots if rb.moving),
        "moving": sum(int(rb.moving) for rb in ep.result.robots),
    }


def add_counts(total: dict, part: dict) -> dict:
    """Sum two count dicts key by key."""
    return {k: total.get(k, 0) + part.get(k, 0) for k in {*total, *part}}


def rollout_cfg(cfg: DictConfig) -> DictConfig:
    """The episode config: the recorder labels key points itself, so the episode does not."""
    return OmegaConf.merge(cfg, {"sim": {"expert_labels": False}})


def planner_samples(scene: Scene, scene_index: int, cfg: DictConfig, store) -> dict:
    """Label every key point of ``data.planner_episodes`` exploration episodes on one map.

    Returns the map's counts (episodes, decisions, labelled, first, agree, reached, moving).
    """
    mix = float(cfg.data.expert_mix)

    def explore(oracle, e):
        return ExpertMixTurn(oracle, mix, [int(scene.seed), EXPLORE_TAG, e, 1])

    counts: dict = {}
    episodes = int(cfg.data.planner_episodes[scene.task])
    for ep in record_map(scene, episodes, rollout_cfg(cfg), (EXPLORE_TAG,), explore):
        counts = add_counts(counts, append_records(store, ep, scene_index))
    return counts


def generate_planner_shard(
    cfg: DictConfig, dataset: str, shard: int, scenes_dir: str | Path, out_path: str | Path
) -> dict:
    """Record the maps ``shard, shard + shards, ...`` of a dataset into one store."""
    from giwt.data.store import GraphStore

    if cfg.data.keypoints != "planner":
        raise ValueError(
            f"data.keypoints={cfg.data.keypoints!r}: planner shards need data.keypoints=planner"
        )
    if not 0 <= shard < cfg.data.shards:
        raise ValueError(f"shard={shard}: must be in [0, data.shards={cfg.data.shards})")
    files = scene_files(scenes_dir, cfg.data.scenes)
    missing = [str(f) for f in files[shard :: cfg.data.shards] if not f.exists()]
    if missing:
        raise FileNotFoundError(f"scene files missing for {dataset}: {missing[:3]}")
    t0 = time.perf_counter()
    store = GraphStore(attrs=store_attrs(cfg))
    per_scene = {}
    indices = list(range(shard, cfg.data.scenes, cfg.data.shards))
    for k in tqdm(indices, desc=f"planner {dataset} shard {shard}", mininterval=2):
        per_scene[str(k)] = planner_samples(Scene.load(files[k]), k, cfg, store)
    store.finalize()
    store.save(out_path)
    summary = {
        "dataset": dataset,
        "shard": shard,
        "scenes": len(indices),
        "seconds": time.perf_counter() - t0,
        **store.label_balance(),
    }
    summary["samples_per_second"] = summary["graphs"] / max(summary["seconds"], 1e-9)
    write_json(Path(out_path).with_suffix(".json"), {**summary, "per_scene": per_scene})
    return summary


def decision_shares(counts: dict) -> dict:
    """Decisions per episode and the first/later shares of the labelled key points."""
    labelled = counts.get("labelled", 0)
    episodes = counts.get("episodes", 0)
    first = counts.get("first", 0)
    return {
        **{k: int(v) for k, v in sorted(counts.items())},
        "decisions_per_episode": counts.get("decisions", 0) / episodes if episodes else 0.0,
        "first_share": first / labelled if labelled else float("nan"),
        "later_share": (labelled - first) / labelled if labelled else float("nan"),
        "agreement": counts.get("agree", 0) / labelled if labelled else float("nan"),
    }


def merge_planner_shards(
    cfg: DictConfig, dataset: str, shard_paths: list[str | Path], out_dir: str | Path
) -> dict:
    """:func:`giwt.data.generate.merge_shards`, plus the planner block of the manifest.

    The block gives the exploration mix, the episodes per map, and per split the decisions
    per episode and the first/later shares of the labelled key points.
    """
    manifest = merge_shards(cfg, dataset, shard_paths, out_dir)
    assign = split_of_scenes(int(cfg.data.scenes), cfg.data.splits, manifest["split_seed"])
    per_split: dict = {name: {} for name in SPLITS}
    for p in shard_paths:
        for k, c in json.loads(Path(p).with_suffix(".json").read_text())["per_scene"].items():
            per_split[assign[int(k)]] = add_counts(per_split[assign[int(k)]], c)
    total: dict = {}
    for c in per_split.values():
        total = add_counts(total, c)
    _, task, _ = dataset_spec(cfg, dataset)
    manifest["keypoints"] = "planner"
    manifest["config"]["data"].update(  # the planner-key-point values that made these labels
        keypoints="planner",
        expert_mix=float(cfg.data.expert_mix),
        planner_episodes=OmegaConf.to_container(cfg.data.planner_episodes),
    )
    manifest["planner"] = {
        "expert_mix": float(cfg.data.expert_mix),
        "episodes_per_map": int(cfg.data.planner_episodes[task]),
        "moving": moving_of(task),
        "splits": {name: decision_shares(c) for name, c in per_split.items()},
        "total": decision_shares(total),
    }
    write_json(Path(out_dir) / "manifest.json", manifest)
    return manifest


# ---------------------------------------------------------------------- tracked entry points
@reads(*PLANNER_SECTIONS)
def generate_planner_shard_tracked(
    cfg: DictConfig, dataset: str, shard: int, scenes_dir: str | Path, out_path: str | Path
) -> dict:
    """:func:`generate_planner_shard` as an MLflow run of the data experiment."""
    summary = tracked_call(
        cfg,
        "data",
        f"planner-{dataset}-{shard}",
        data_params(cfg),
        {"dataset": dataset, "step": "planner", "shard": shard},
        lambda: generate_planner_shard(cfg, dataset, shard, scenes_dir, out_path),
    )
    log.info("planner %s shard %d: %s", dataset, shard, summary)
    return summary


def _merge_metrics(manifest: dict) -> dict[str, float]:
    """The metrics of a planner dataset run: counts per split and the planner's totals."""
    flat = {f"{split}_{k}": v for split, c in manifest["counts"].items() for k, v in c.items()}
    flat.update({f"planner_{k}": v for k, v in manifest["planner"]["total"].items()})
    return numeric_values(flat)


@reads(*PLANNER_MERGE_SECTIONS)
def merge_planner_shards_tracked(
    cfg: DictConfig, dataset: str, shard_paths: list[str | Path], out_dir: str | Path
) -> dict:
    """:func:`merge_planner_shards` as an MLflow run; the manifest is logged as an artifact."""
    manifest = tracked_call(
        cfg,
        "data",
        f"planner-dataset-{dataset}",
        data_params(cfg),
        {"dataset": dataset, "step": "planner_dataset"},
        lambda: merge_planner_shards(cfg, dataset, shard_paths, out_dir),
        metrics=_merge_metrics,
        artifacts=[Path(out_dir) / "manifest.json"],
    )
    log.info("planner dataset %s: %s", dataset, manifest["counts"])
    return manifest
