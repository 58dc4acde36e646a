"""What a training run adds to its MLflow run: the Table I cell tags, its split files as
dataset inputs, and the reference its metrics file keeps (docs/design.md#experiments-and-outputs).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from giwt.config import data_tag
from giwt.data.dataset import dataset_dir
from giwt.recorded_run import RunRecord
from giwt.tracking import split_dataset

#: The split files every training run logs as dataset inputs, by MLflow input context.
SPLIT_CONTEXTS = ("train", "val", "test")


def _tag(cfg: DictConfig) -> str:
    """The data tag of a run's radii (``r2.5``, ``r2.5c5.0``: giwt.config.data_tag)."""
    return data_tag(cfg.sensor.r_fov, cfg.comm.r_com)


def cell_tags(cfg: DictConfig) -> dict[str, str]:
    """``variant`` and ``cell`` tags of a training run: the seeds of one (dataset, model,
    variant, r_fov, r_com) share ``cell``, so the UI's Group by cell gives Table I's means.

    The variant lists the values of ``logger.ui.variant_keys`` (dotted config keys) that the
    config has (a model config holds only its network's keys, so the CNN has no ``beta``);
    ``default`` when none is left.
    """
    parts = []
    for key in cfg.logger.ui.variant_keys:
        name = str(key).rpartition(".")[2]
        value = OmegaConf.select(cfg, str(key))
        if value is None:
            continue
        parts.append(f"{name}={str(value).lower() if isinstance(value, bool) else value}")
    variant = ",".join(parts) or "default"
    cell = f"{cfg.data.name}/{cfg.model.name}/{variant}/{_tag(cfg)}"
    return {"variant": variant, "cell": cell}


def split_files(cfg: DictConfig) -> dict[str, list[Path]]:
    """The store files of each split of the pooled datasets ``cfg.data.datasets``."""
    return {
        split: [dataset_dir(cfg, name) / f"{split}.npz" for name in cfg.data.datasets]
        for split in SPLIT_CONTEXTS
    }


def log_split_inputs(mlflow: Any, cfg: DictConfig) -> None:
    """Log every split file of the run's datasets as an input with context train/val/test."""
    for split, files in split_files(cfg).items():
        for name, path in zip(cfg.data.datasets, files, strict=True):
            label = f"{name}/{_tag(cfg)}/{split}"
            if isinstance(mlflow, RunRecord):
                mlflow.log_split_input(path, label, split)
            else:
                mlflow.log_input(split_dataset(path, label), context=split)


def run_reference(mlflow: Any) -> dict[str, str]:
    """What a metrics file keeps to find its MLflow run: the run id, or for a recorded run
    the key that its ``giwt.run_key`` tag carries once it is logged.
    """
    if isinstance(mlflow, RunRecord):
        return mlflow.reference()
    return {"mlflow_run_id": mlflow.active_run().info.run_id}
