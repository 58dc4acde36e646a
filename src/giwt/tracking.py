"""MLflow helpers every stage uses (SPEC 7, 10): one local SQLite store, an experiment per stage.

The store is created once by :func:`init_store` (Snakemake's ``mlflow_init`` rule) before
parallel jobs start, because several processes creating a fresh SQLite store race.
"""

from __future__ import annotations

import contextlib
import logging
import os
import subprocess
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from giwt.config import reads

log = logging.getLogger(__name__)


def _mlflow():
    os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")
    import mlflow

    return mlflow


def store_path(cfg: DictConfig) -> Path:
    """The SQLite file behind ``paths.mlflow_uri``."""
    uri = cfg.logger.tracking_uri
    if not uri.startswith("sqlite:///"):
        raise ValueError(f"logger.tracking_uri={uri!r}: only a local sqlite:/// store is supported")
    return Path(uri[len("sqlite:///"):])


def artifact_root(cfg: DictConfig) -> str:
    """Artifact location beside the store (plain files, readable without a server)."""
    return (store_path(cfg).parent / "artifacts").resolve().as_uri()


@reads()
def init_store(cfg: DictConfig) -> list[str]:
    """Create the store and one experiment per stage; idempotent. Returns experiment ids."""
    mlflow = _mlflow()
    store_path(cfg).parent.mkdir(parents=True, exist_ok=True)
    mlflow.set_tracking_uri(cfg.logger.tracking_uri)
    client = mlflow.MlflowClient()
    ids = []
    for stage, name in cfg.logger.experiments.items():
        exp = client.get_experiment_by_name(name)
        if exp is None:
            ids.append(client.create_experiment(
                name, artifact_location=f"{artifact_root(cfg)}/{stage}",
                tags={"stage": stage}))
        else:
            ids.append(exp.experiment_id)
    return ids


def flatten(d: Mapping | DictConfig, prefix: str = "") -> dict[str, Any]:
    """Flatten a nested config into ``a.b.c`` keys (lists become strings)."""
    if isinstance(d, DictConfig):
        d = OmegaConf.to_container(d, resolve=True)
    out: dict[str, Any] = {}
    for key, value in d.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def git_commit() -> str:
    """The repository's HEAD commit, or 'unknown'."""
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, timeout=5, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


@contextlib.contextmanager
def mlflow_run(cfg: DictConfig, stage: str, run_name: str, params: Mapping | None = None,
               tags: Mapping | None = None, nested: bool = False) -> Iterator[Any]:
    """Open an MLflow run in the stage's experiment; yields the ``mlflow`` module (or None
    when ``logger.enabled`` is false, so callers can skip logging)."""
    if not cfg.logger.enabled:
        yield None
        return
    mlflow = _mlflow()
    if not store_path(cfg).exists():
        init_store(cfg)
    mlflow.set_tracking_uri(cfg.logger.tracking_uri)
    mlflow.set_experiment(cfg.logger.experiments[stage])
    base_tags = {"stage": stage, "profile": str(cfg.get("profile", "")), "git_commit": git_commit()}
    base_tags.update({k: str(v) for k, v in (tags or {}).items()})
    with mlflow.start_run(run_name=run_name, tags=base_tags, nested=nested):
        if params:
            items = {k: (str(v)[:6000]) for k, v in flatten(params).items()}
            for chunk in _chunks(list(items.items()), 90):
                mlflow.log_params(dict(chunk))
        yield mlflow


def _chunks(items: list, n: int) -> Iterator[list]:
    for start in range(0, len(items), n):
        yield items[start:start + n]
