"""Expert dataset generation: scene sets, sharded key-point labelling, splits.

See docs/design.md#expert-datasets.

The pipeline is scenes -> shards -> dataset. Each step is deterministic given the
config and seed, writes atomically, and returns a summary dict (counts, timing) that the
Snakemake scripts log to MLflow.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from giwt.config import SPLIT_BY, dataset_spec, reads
from giwt.tracking import numeric_values, tracked_call
from giwt.utils import atomic_dir, write_json
from giwt.world import Scene, SceneParams, generate_scene, occupancy_grid, scene_seed
from giwt.world.scene import scene_path

log = logging.getLogger(__name__)

SPLITS = ("train", "test", "val")  # the order of data.splits (3:1:1)


def scene_files(scenes_dir: str | Path, n: int) -> list[Path]:
    """The scene files of a set, in index order."""
    return [scene_path(scenes_dir, k) for k in range(n)]


def generate_scenes(cfg: DictConfig, dataset: str, out_dir: str | Path) -> dict:
    """Write ``data.scenes`` reachability-checked scenes of a dataset into ``out_dir``."""
    map_type, task, number = dataset_spec(cfg, dataset)
    t0 = time.perf_counter()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    obstacles = 0
    for k, path in enumerate(
        tqdm(scene_files(out_dir, cfg.data.scenes), desc=f"scenes {dataset}", mininterval=2)
    ):
        scene = generate_scene(map_type, task, scene_seed(cfg.data.seed, number, k), cfg)
        scene.save(path)
        obstacles += len(scene.obstacles)
    summary = {
        "dataset": dataset,
        "map_type": map_type,
        "task": task,
        "scenes": int(cfg.data.scenes),
        "mean_obstacles": obstacles / cfg.data.scenes,
        "seconds": time.perf_counter() - t0,
    }
    write_json(out_dir / "index.json", {k: v for k, v in summary.items() if k != "seconds"})
    return summary


def expert_samples(scene: Scene, scene_index: int, cfg: DictConfig, store) -> int:
    """Label every key point of ``data.snapshots_per_scene`` robot redraws of one map.

    Returns the number of graphs appended to ``store``.
    """
    from giwt.data.graph import build_graph
    from giwt.expert import expert_label, is_key_point
    from giwt.expert.snapshots import scene_snapshots
    from giwt.sensing import comm_neighbours

    p = SceneParams.from_cfg(cfg)
    free = ~occupancy_grid(scene, p.resolution, p.r_protect)
    geometry = scene.geometry(wall_thickness=float(cfg.world.wall_thickness))
    added = 0
    for snap in scene_snapshots(scene, cfg, free, geometry):
        pos, goals, yaws, scans = snap.pos, snap.goals, snap.yaws, snap.scans
        adjacency = comm_neighbours(pos, geometry, cfg.comm.r_com, cfg.comm.require_los)
        for i in range(len(pos)):
            if not is_key_point(
                scans[i], yaws[i], pos[i], goals[i], p.r_protect, cfg.expert.key_dist
            ):
                continue
            label = expert_label(snap.scene, pos[i], goals[i], free=free, cfg=cfg)
            if label.label == 0:  # unreachable from here: no label
                continue
            data = build_graph(i, pos, goals[i], scans, yaws, adjacency, cfg)
            store.append(
                data,
                y=0 if label.label > 0 else 1,
                path_length=label.length_m,
                scene_seed=scene.seed,
                scene_index=scene_index,
                snapshot=snap.index,
                robot=i,
                pos=pos[i],
                goal=goals[i],
            )
            added += 1
    return added


def store_attrs(cfg: DictConfig) -> dict:
    """Attributes that a model must agree with to read a store (``r_com``: the cell grid)."""
    s = cfg.sensor
    return {
        "r_fov": float(s.r_fov),
        "r_com": float(cfg.comm.r_com),
        "map_size": int(s.map_size),
        "resolution": float(s.map_resolution),
        "beams": int(s.beams),
    }


def generate_shard(
    cfg: DictConfig, dataset: str, shard: int, scenes_dir: str | Path, out_path: str | Path
) -> dict:
    """Label the scenes ``shard, shard + shards, ...`` of a dataset into one store file."""
    from giwt.data.store import GraphStore

    if not 0 <= shard < cfg.data.shards:
        raise ValueError(f"shard={shard}: must be in [0, data.shards={cfg.data.shards})")
    files = scene_files(scenes_dir, cfg.data.scenes)
    missing = [str(f) for f in files[shard :: cfg.data.shards] if not f.exists()]
    if missing:
        raise FileNotFoundError(f"scene files missing for {dataset}: {missing[:3]}")
    t0 = time.perf_counter()
    store = GraphStore(attrs=store_attrs(cfg))
    indices = list(range(shard, cfg.data.scenes, cfg.data.shards))
    for k in tqdm(indices, desc=f"expert {dataset} shard {shard}", mininterval=2):
        expert_samples(Scene.load(files[k]), k, cfg, store)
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
    write_json(Path(out_path).with_suffix(".json"), summary)
    return summary


def split_of_scenes(n_scenes: int, splits, seed: int) -> np.ndarray:
    """Assign each map index a split name, 3:1:1 by map: no test map is trained on.

    See docs/design.md#splits-by-map.
    """
    splits = [int(v) for v in splits]
    order = np.random.default_rng(seed).permutation(n_scenes)
    n_train = int(round(n_scenes * splits[0] / sum(splits)))
    n_test = int(round(n_scenes * splits[1] / sum(splits)))
    out = np.empty(n_scenes, dtype=object)
    out[order[:n_train]] = "train"
    out[order[n_train : n_train + n_test]] = "test"
    out[order[n_train + n_test :]] = "val"
    return out


def split_assignment(
    scene_index: np.ndarray, n_scenes: int, splits, seed: int, split_by: str
) -> np.ndarray:
    """The split name of every graph (``scene_index``: its map), by map or by sample.

    See docs/design.md#splits-by-map.
    """
    if split_by == "map":
        return split_of_scenes(n_scenes, splits, seed)[np.asarray(scene_index)]
    if split_by == "sample":
        return split_of_scenes(len(scene_index), splits, seed)
    raise ValueError(f"data.split_by={split_by!r}: must be one of {SPLIT_BY}")


#: The config sections that determine a dataset, and the keys of ``data`` that do (the
#: batch size and the training pools are read by training only).
DATA_SECTIONS = ("world", "robot", "task", "sensor", "comm", "expert")
DATA_KEYS = ("catalog", "scenes", "snapshots_per_scene", "shards", "splits", "split_by", "seed")
#: What each step reads: scenes need the map and robot layout, shards add perception and
#: the expert, the merge writes all of it into the manifest.
SCENE_READS = ("world", "robot", "task", "data.catalog", "data.scenes", "data.seed")
SHARD_READS = (*DATA_SECTIONS, "data.scenes", "data.shards", "data.snapshots_per_scene")
MERGE_READS = (*DATA_SECTIONS, *(f"data.{k}" for k in DATA_KEYS), "profile")


def data_config(cfg: DictConfig) -> dict:
    """The resolved config values that determine a dataset (manifest and MLflow params)."""
    out = {k: OmegaConf.to_container(cfg[k], resolve=True) for k in DATA_SECTIONS}
    out["data"] = {
        k: OmegaConf.to_container(cfg.data[k], resolve=True)
        if OmegaConf.is_config(cfg.data[k])
        else cfg.data[k]
        for k in DATA_KEYS
    }
    return out


def merge_shards(
    cfg: DictConfig, dataset: str, shard_paths: list[str | Path], out_dir: str | Path
) -> dict:
    """Merge shards into ``train/test/val.npz`` and a ``manifest.json``.

    See docs/design.md#expert-datasets.
    """
    from giwt.data.store import GraphStore

    t0 = time.perf_counter()
    _, _, number = dataset_spec(cfg, dataset)
    store = GraphStore.concat([GraphStore.load(p) for p in shard_paths])
    key = np.lexsort((store.meta["robot"], store.meta["snapshot"], store.meta["scene_index"]))
    store = store.select(key)
    split_seed = int(cfg.data.seed) + number
    by_map = split_of_scenes(int(cfg.data.scenes), cfg.data.splits, split_seed)
    assign = split_assignment(
        store.meta["scene_index"],
        int(cfg.data.scenes),
        cfg.data.splits,
        split_seed,
        str(cfg.data.split_by),
    )
    out_dir = Path(out_dir)
    counts = {}
    for name in SPLITS:
        part = store.select(np.flatnonzero(assign == name))
        part.save(out_dir / f"{name}.npz")
        maps = (
            int((by_map == name).sum())
            if cfg.data.split_by == "map"
            else len(np.unique(store.meta["scene_index"][assign == name]))
        )
        counts[name] = {**part.label_balance(), "maps": maps}
    shard_seconds = 0.0
    for p in shard_paths:
        side = Path(p).with_suffix(".json")
        if side.exists():
            shard_seconds += json.loads(side.read_text())["seconds"]
    manifest = {
        "dataset": dataset,
        "seed": int(cfg.data.seed),
        "split_seed": split_seed,
        "profile": str(cfg.get("profile", "")),
        "config": data_config(cfg),
        "counts": counts,
        "total": store.label_balance(),
        "seconds": {"shards": shard_seconds, "merge": time.perf_counter() - t0},
    }
    write_json(out_dir / "manifest.json", manifest)
    return manifest


# ---------------------------------------------------------------------- tracked entry points
def data_params(cfg: DictConfig) -> dict:
    """The params of a data-experiment run: the data config (its catalog left out) and seed."""
    params = data_config(cfg)
    params["data"] = {k: v for k, v in params["data"].items() if k != "catalog"}
    return params | {"seed": int(cfg.seed)}


@reads(*SCENE_READS)
def generate_scenes_tracked(cfg: DictConfig, dataset: str, out_dir: str | Path) -> dict:
    """:func:`generate_scenes` into a temporary directory renamed at the end, as an MLflow run."""
    with atomic_dir(out_dir) as tmp:
        summary = tracked_call(
            cfg,
            "data",
            f"scenes-{dataset}",
            data_params(cfg),
            {"dataset": dataset, "step": "scenes"},
            lambda: generate_scenes(cfg, dataset, tmp),
        )
    log.info("scenes %s: %s", dataset, summary)
    return summary


@reads(*SHARD_READS)
def generate_shard_tracked(
    cfg: DictConfig, dataset: str, shard: int, scenes_dir: str | Path, out_path: str | Path
) -> dict:
    """:func:`generate_shard` as an MLflow run with its params, counts and timing."""
    summary = tracked_call(
        cfg,
        "data",
        f"expert-{dataset}-{shard}",
        data_params(cfg),
        {"dataset": dataset, "step": "expert", "shard": shard},
        lambda: generate_shard(cfg, dataset, shard, scenes_dir, out_path),
    )
    log.info("expert %s shard %d: %s", dataset, shard, summary)
    return summary


def _merge_metrics(manifest: dict) -> dict[str, float]:
    """The metrics of a dataset run: counts per split, the totals and the shards' seconds."""
    flat = {f"{split}_{k}": v for split, c in manifest["counts"].items() for k, v in c.items()}
    return numeric_values(
        {
            **flat,
            **{f"total_{k}": v for k, v in manifest["total"].items()},
            "seconds_shards": manifest["seconds"]["shards"],
        }
    )


@reads(*MERGE_READS)
def merge_shards_tracked(
    cfg: DictConfig, dataset: str, shard_paths: list[str | Path], out_dir: str | Path
) -> dict:
    """:func:`merge_shards` as an MLflow run; the manifest is logged as an artifact."""
    manifest = tracked_call(
        cfg,
        "data",
        f"dataset-{dataset}",
        data_params(cfg),
        {"dataset": dataset, "step": "dataset"},
        lambda: merge_shards(cfg, dataset, shard_paths, out_dir),
        metrics=_merge_metrics,
        artifacts=[Path(out_dir) / "manifest.json"],
    )
    log.info("dataset %s: %s", dataset, manifest["counts"])
    return manifest
