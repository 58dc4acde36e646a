"""DAgger on the planner's own key points: one round of rollouts, labels, aggregation.

See docs/design.md#dagger.

Round k rolls the policy trained after round k - 1 out on the TRAINING maps of each dataset
of a pool (the train split of its base dataset, docs/design.md#splits-by-map; never its test
or validation maps, never the rollout evaluation maps), records every key point it meets
with the A* label (:class:`giwt.imitation.recording.RecordingTurn` around the trained
:class:`~giwt.planner.policies.ModelTurn`), and writes, per dataset, the round-(k-1) train
split with the new graphs appended; test and validation are carried over unchanged. A
training run reads round k through ``data.dagger_dir`` (``giwt.data.dataset.dataset_dir``).
Layout of a round directory (the same as ``data/datasets``): ``summary.json`` and, per
dataset, ``<dataset>/<r_fov>/`` holding ``train.npz``, ``test.npz``, ``val.npz`` and
``manifest.json`` (the base manifest with a ``dagger`` list, one entry per round so far).
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from giwt.config import data_tag, reads
from giwt.data.generate import data_params, split_of_scenes, store_attrs
from giwt.imitation.planner_data import (
    DAGGER_TAG,
    add_counts,
    append_records,
    decision_shares,
    record_map,
    rollout_cfg,
)
from giwt.tracking import tracked_call
from giwt.utils import atomic_dir, atomic_path, write_json
from giwt.world import Scene
from giwt.world.scene import scene_files

log = logging.getLogger(__name__)

#: Config values :func:`dagger_round` reads (its rule's digest); the model comes with the
#: checkpoint, the maps and splits with the previous round's manifests.
DAGGER_SECTIONS = (
    "world",
    "robot",
    "task",
    "sensor",
    "comm",
    "expert",
    "planner",
    "sim",
    "data.planner_episodes",
    "data.pools",
    "data.catalog",
    "data.dagger_rounds",
    "trainer.device",
    "trainer.threads",
)  # the policy's model (ModelTurn)


class DaggerError(RuntimeError):
    """A DAgger round cannot go on (no key point met, bad round number, base data missing)."""


def pool_members(cfg: DictConfig, pool: str) -> list[str]:
    """The datasets of a pool (``data.pools``), or the dataset itself."""
    if pool in cfg.data.pools:
        return list(cfg.data.pools[pool])
    if pool in cfg.data.catalog:
        return [pool]
    raise DaggerError(
        f"unknown pool or dataset {pool!r}: known pools {list(cfg.data.pools)}, "
        f"datasets {list(cfg.data.catalog)}"
    )


def train_maps(manifest: Mapping) -> np.ndarray:
    """Map indices of the train split of a dataset, from its manifest.

    See docs/design.md#splits-by-map.
    """
    d = manifest["config"]["data"]
    assign = split_of_scenes(int(d["scenes"]), d["splits"], int(manifest["split_seed"]))
    return np.flatnonzero(assign == "train")


def dagger_round(
    cfg: DictConfig,
    pool: str,
    round_k: int,
    model: str,
    checkpoint: str | Path,
    scenes_dirs: Mapping[str, str | Path],
    previous_dir: str | Path,
    out_dir: str | Path,
) -> dict:
    """Run DAgger round ``round_k`` of a pool and write its aggregated data to ``out_dir``.

    Args:
        cfg: composed config (``data.dagger_rounds`` bounds ``round_k``).
        pool: a pool of ``data.pools`` (e.g. ``task1``) or one dataset.
        round_k: the round, 1 .. ``data.dagger_rounds``.
        model: the policy's model name (cnn, sage, gat, giwt).
        checkpoint: the checkpoint trained on the round-(k-1) data.
        scenes_dirs: dataset -> its scene directory, for every dataset of the pool.
        previous_dir: root of the round-(k-1) data (round 1: the base datasets' root, e.g.
            ``data/planner`` or ``data/datasets``), holding ``<dataset>/<r_fov>/``.
        out_dir: root of this round's data.

    Returns:
        A summary: per dataset the new graphs and decision counts, and their total.

    Raises:
        DaggerError: ``round_k`` out of range, base data missing, or no key point met on
            the training maps (the message names the round and the model).
    """
    from giwt.data.store import GraphStore
    from giwt.planner.policies import ModelTurn

    rounds = int(cfg.data.dagger_rounds)
    if not 1 <= int(round_k) <= rounds:
        raise DaggerError(f"DAgger round {round_k}: must be in [1, data.dagger_rounds={rounds}]")
    members = pool_members(cfg, pool)
    fov = data_tag(cfg.sensor.r_fov, cfg.comm.r_com)  # dataset_dir's tag
    policy = ModelTurn(model, checkpoint, cfg)
    t0 = time.perf_counter()
    ep_cfg = rollout_cfg(cfg)
    per_dataset, total, stores = {}, {}, {}
    for name in members:
        prev = Path(previous_dir) / name / fov
        if not (prev / "manifest.json").exists():
            raise DaggerError(
                f"DAgger round {round_k}: {prev}/manifest.json missing (base data of {name})"
            )
        manifest = json.loads((prev / "manifest.json").read_text())
        files = scene_files(scenes_dirs[name])
        maps = train_maps(manifest)
        missing = [int(k) for k in maps if int(k) not in files]
        if missing:
            raise DaggerError(
                f"DAgger round {round_k}: {scenes_dirs[name]} lacks the scene files "
                f"of training maps {missing[:5]} of {name}"
            )
        new = GraphStore(attrs=store_attrs(cfg))
        counts: dict = {}
        for k in maps:
            scene = Scene.load(files[int(k)])
            episodes = int(cfg.data.planner_episodes[scene.task])
            for ep in record_map(
                scene, episodes, ep_cfg, (DAGGER_TAG, int(round_k)), lambda oracle, e: policy
            ):
                counts = add_counts(counts, append_records(new, ep, int(k)))
        new.finalize()
        stores[name] = (prev, manifest, new)
        per_dataset[name] = {"train_maps": len(maps), **decision_shares(counts)}
        total = add_counts(total, counts)
    if total.get("labelled", 0) == 0:
        raise DaggerError(
            f"DAgger round {round_k}: the {model} policy ({checkpoint}) met no key point on the "
            f"training maps of {pool} ({sum(v['train_maps'] for v in per_dataset.values())} "
            "maps); nothing to aggregate"
        )
    summary = {
        "pool": pool,
        "round": int(round_k),
        "model": model,
        "seconds": time.perf_counter() - t0,
        "datasets": per_dataset,
        "total": decision_shares(total),
    }
    with atomic_dir(out_dir) as tmp:
        write_json(tmp / "summary.json", summary)
        for name, (prev, manifest, new) in stores.items():
            out = tmp / name / fov
            out.mkdir(parents=True)
            train = GraphStore.concat([GraphStore.load(prev / "train.npz"), new])
            train.save(out / "train.npz")
            for split in ("test", "val"):
                with atomic_path(out / f"{split}.npz") as part:
                    shutil.copyfile(prev / f"{split}.npz", part)
            manifest["counts"]["train"] = {
                **train.label_balance(),
                "maps": manifest["counts"]["train"]["maps"],
            }
            manifest["dagger"] = [
                *manifest.get("dagger", []),
                {
                    "round": int(round_k),
                    "model": model,
                    "checkpoint": str(checkpoint),
                    "new": {**new.label_balance(), **per_dataset[name]},
                },
            ]
            write_json(out / "manifest.json", manifest)
    return summary


@reads(*DAGGER_SECTIONS)
def dagger_round_tracked(
    cfg: DictConfig,
    pool: str,
    round_k: int,
    model: str,
    checkpoint: str | Path,
    scenes_dirs: Mapping[str, str | Path],
    previous_dir: str | Path,
    out_dir: str | Path,
) -> dict:
    """:func:`dagger_round` as an MLflow run of the data experiment (one run per round)."""
    params = {
        **data_params(cfg),
        "dagger": {
            "pool": pool,
            "round": int(round_k),
            "model": model,
            "checkpoint": str(checkpoint),
        },
    }
    summary = tracked_call(
        cfg,
        "data",
        f"dagger-{pool}-{model}-round{round_k}",
        params,
        {"step": "dagger", "pool": pool, "model": model, "round": int(round_k)},
        lambda: dagger_round(
            cfg, pool, round_k, model, checkpoint, scenes_dirs, previous_dir, out_dir
        ),
        metrics=lambda s: (
            {f"new_{k}": float(v) for k, v in s["total"].items()} | {"seconds": s["seconds"]}
        ),
        artifacts=[Path(out_dir) / "summary.json"],
    )
    log.info("dagger %s round %d: %s", pool, round_k, summary["total"])
    return summary
