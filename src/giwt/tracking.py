"""MLflow helpers every stage uses: one local SQLite store, an experiment per stage.

See docs/design.md#experiments-and-outputs and docs/design.md#tool-pitfalls.

The store is created once by :func:`init_store` (Snakemake's ``mlflow_init`` rule) before
parallel jobs start, because several processes creating a fresh SQLite store race. The
experiments carry the tags that make ``mlflow ui`` open them as model training with a saved
runs-table view (``logger.ui``); training runs log their splits as dataset inputs.
"""

from __future__ import annotations

import contextlib
import functools
import json
import logging
import os
import subprocess
import time
import warnings
import zipfile
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from giwt.config import reads

log = logging.getLogger(__name__)

#: Experiment tag the MLflow UI reads for an experiment's kind (value: ``logger.ui.experiment_kind``).
KIND_TAG = "mlflow.experimentKind"
#: Prefix of the experiment tags holding saved runs-table views (MLflow 3.18 JS bundle).
VIEW_TAG_PREFIX = "mlflow.sharedViewState."
#: The split files every training run logs as dataset inputs, by MLflow input context.
SPLIT_CONTEXTS = ("train", "val", "test")


def mlflow_module() -> Any:
    """The ``mlflow`` module, imported on first use (its import alone takes seconds)."""
    os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")
    import mlflow

    return mlflow


_WORKER: tuple[int, ThreadPoolExecutor] | None = None


def _worker() -> ThreadPoolExecutor:
    """The process's single MLflow thread (a new one after a fork)."""
    global _WORKER
    if _WORKER is None or _WORKER[0] != os.getpid():
        _WORKER = (os.getpid(), ThreadPoolExecutor(1, thread_name_prefix="giwt-mlflow"))
    return _WORKER[1]


class MlflowOnThread:
    """The ``mlflow`` module with every call run, synchronously, on one worker thread.

    A training step's activation buffers are reused in the main thread's glibc heap.
    MLflow's per-call allocations (SQLAlchemy sessions, caches) made on that thread land
    between them and fragment it: about 30 MB more resident set per logged epoch.
    On a thread of its own MLflow allocates from another arena. The caller waits for each
    call, so the order, return values and exceptions are those of a direct call; the
    active run lives on the worker, where every call of :func:`mlflow_run` is made.
    """

    def __init__(self, module: Any) -> None:
        self._module = module

    def call(self, fn: Callable, *args: Any, **kwargs: Any) -> Any:
        """``fn(*args, **kwargs)`` on the MLflow thread."""
        return _worker().submit(fn, *args, **kwargs).result()

    def __getattr__(self, name: str) -> Any:
        value = getattr(self._module, name)
        if callable(value) and not isinstance(value, type):
            return functools.partial(self.call, value)
        return value  # submodules, constants and classes as they are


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
    """Create the store and one experiment per stage with its UI tags; idempotent (an
    existing experiment gets missing or changed UI tags). Returns experiment ids."""
    mlflow = mlflow_module()
    store_path(cfg).parent.mkdir(parents=True, exist_ok=True)
    mlflow.set_tracking_uri(cfg.logger.tracking_uri)
    client = mlflow.MlflowClient()
    ids = []
    for stage, name in cfg.logger.experiments.items():
        tags = experiment_tags(cfg, stage)
        exp = client.get_experiment_by_name(name)
        if exp is None:
            ids.append(client.create_experiment(
                name, artifact_location=f"{artifact_root(cfg)}/{stage}", tags=tags))
            continue
        ids.append(exp.experiment_id)
        for key, value in tags.items():
            if not _same_tag(exp.tags.get(key), value):
                client.set_experiment_tag(exp.experiment_id, key, value)
    return ids


def experiment_tags(cfg: DictConfig, stage: str) -> dict[str, str]:
    """Tags of a stage's experiment: the stage, the UI's experiment kind (model training, so
    ``mlflow ui`` opens the runs table, not the GenAI trace page) and the stage's saved view."""
    ui = cfg.logger.ui
    tags = {"stage": stage, KIND_TAG: str(ui.experiment_kind)}
    if stage in ui.views:
        tags[VIEW_TAG_PREFIX + view_key(stage)] = json.dumps({
            "name": str(ui.views[stage].name), "createdAt": int(time.time() * 1000),
            "state": json.dumps(view_state(ui.views[stage]), sort_keys=True)})
    return tags


def view_key(stage: str) -> str:
    """Key of a stage's saved view (``?viewStateShareKey=<key>`` in a UI link)."""
    return f"giwt-{stage}"


def view_state(view: Mapping | DictConfig) -> dict[str, Any]:
    """Runs-table state of a saved view, as MLflow 3.18's UI stores it: columns
    (``<type>.`<key>```), the sort, and grouping by tags with the mean of each metric."""
    unknown = set(view) - {"name", "group_by", "tags", "metrics", "order_by"}
    if unknown:
        raise ValueError(f"logger.ui.views: unknown field(s) {sorted(unknown)}")
    columns = ["attributes.`Dataset`"] + [f"tags.`{t}`" for t in view.tags] + [
        f"metrics.`{m}`" for m in view.metrics]
    return {
        "selectedColumns": columns,
        "orderByKey": f"metrics.`{view.order_by}`",
        "orderByAsc": False,
        "groupBy": {"aggregateFunction": "average",
                    "groupByKeys": [{"mode": "tag", "groupByData": str(t)} for t in view.group_by]},
    }


def _same_tag(old: str | None, new: str) -> bool:
    """Equal tag values; a saved view compares by name and state, not by its timestamp."""
    if old is None or not new.startswith("{"):
        return old == new
    try:
        a, b = json.loads(old), json.loads(new)
    except ValueError:
        return False
    return isinstance(a, dict) and all(a.get(k) == b.get(k) for k in ("name", "state"))


def runs_url(base_url: str, experiment_id: str, stage: str, cfg: DictConfig) -> str:
    """A UI link to an experiment's runs table in the model-training workflow, with the
    stage's saved view when it has one. MLflow 3.18 picks the GenAI or model-training
    navigation from the browser's ``workflowType`` (URL, else local storage, else GenAI)."""
    url = f"{base_url.rstrip('/')}/#/experiments/{experiment_id}/runs?workflowType=machine_learning"
    if stage in cfg.logger.ui.views:
        url += f"&viewStateShareKey={view_key(stage)}"
    return url


def cell_tags(cfg: DictConfig) -> dict[str, str]:
    """``variant`` and ``cell`` tags of a training run: the seeds of one (dataset, model,
    variant, r_fov) share ``cell``, so the UI's Group by cell gives Table I's means.

    The variant lists the values of ``logger.ui.variant_keys`` (dotted config keys) that the
    config has (a model config holds only its network's keys, so the CNN has no ``beta``);
    ``default`` when none is left."""
    from giwt.config import fov_tag

    parts = []
    for key in cfg.logger.ui.variant_keys:
        name = str(key).rpartition(".")[2]
        value = OmegaConf.select(cfg, str(key))
        if value is None:
            continue
        parts.append(f"{name}={str(value).lower() if isinstance(value, bool) else value}")
    variant = ",".join(parts) or "default"
    cell = f"{cfg.data.name}/{cfg.model.name}/{variant}/{fov_tag(cfg.sensor.r_fov)}"
    return {"variant": variant, "cell": cell}


def split_files(cfg: DictConfig) -> dict[str, list[Path]]:
    """The store files of each split of the pooled datasets ``cfg.data.datasets``."""
    from giwt.data.dataset import dataset_dir

    return {split: [dataset_dir(cfg, name) / f"{split}.npz" for name in cfg.data.datasets]
            for split in SPLIT_CONTEXTS}


def split_summary(path: str | os.PathLike) -> tuple[str, dict[str, int]]:
    """Digest and graph/node counts of one split file, from its metadata only: the digest
    hashes the zip members' CRC-32s and sizes (np.savez stores them), the counts come from
    ``node_ptr``; the maps are never read."""
    import hashlib

    import numpy as np

    with zipfile.ZipFile(path) as zf:
        members = sorted((i.filename, i.CRC, i.file_size) for i in zf.infolist())
    digest = hashlib.sha256(json.dumps(members).encode()).hexdigest()[:16]
    with np.load(path) as z:
        ptr = z["node_ptr"]
    return digest, {"graphs": int(len(ptr) - 1), "nodes": int(ptr[-1]) if len(ptr) else 0}


def split_dataset(path: str | os.PathLike, name: str, digest: str | None = None,
                  profile: Mapping[str, int] | None = None) -> Any:
    """An MLflow dataset for one split file; its digest and counts are
    :func:`split_summary`'s unless given (a recorded run summarised them when it ran)."""
    from mlflow.data.dataset_source_registry import resolve_dataset_source
    from mlflow.data.meta_dataset import MetaDataset

    path = Path(path).resolve()
    if digest is None or profile is None:
        digest, profile = split_summary(path)
    counts = dict(profile)
    with warnings.catch_warnings():  # 3.18 registers the local source twice and warns
        warnings.simplefilter("ignore", UserWarning)
        source = resolve_dataset_source(str(path))

    class SplitDataset(MetaDataset):
        @property
        def profile(self) -> dict:
            return counts

        def to_dict(self) -> dict[str, str]:
            return {**super().to_dict(), "profile": json.dumps(counts)}

    return SplitDataset(source, name=name, digest=digest)


def log_split_inputs(mlflow: Any, cfg: DictConfig) -> None:
    """Log every split file of the run's datasets as an input with context train/val/test."""
    from giwt.config import fov_tag
    from giwt.run_records import RunRecord

    for split, files in split_files(cfg).items():
        for name, path in zip(cfg.data.datasets, files):
            label = f"{name}/{fov_tag(cfg.sensor.r_fov)}/{split}"
            if isinstance(mlflow, RunRecord):
                mlflow.log_split_input(path, label, split)
            else:
                mlflow.log_input(split_dataset(path, label), context=split)


def run_reference(mlflow: Any) -> dict[str, str]:
    """What a metrics file keeps to find its MLflow run: the run id, or for a recorded run
    the key that its ``giwt.run_key`` tag carries once it is logged."""
    from giwt.run_records import RunRecord

    if isinstance(mlflow, RunRecord):
        return mlflow.reference()
    return {"mlflow_run_id": mlflow.active_run().info.run_id}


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
    """Open an MLflow run in the stage's experiment; yields the ``mlflow`` module, its calls
    run on the MLflow thread (:class:`MlflowOnThread`), or None when ``logger.enabled`` is
    false, so callers can skip logging."""
    if not cfg.logger.enabled:
        yield None
        return
    base_tags = {"stage": stage, "profile": str(cfg.get("profile", "")), "git_commit": git_commit()}
    base_tags.update({k: str(v) for k, v in (tags or {}).items()})
    items = {k: (str(v)[:6000]) for k, v in flatten(params).items()} if params else {}
    if cfg.logger.defer and not nested:  # the workflow logs the record when it ends
        from giwt.run_records import RunRecord, pending_dir

        record = RunRecord(cfg.logger.experiments[stage], run_name, base_tags, pending_dir(cfg))
        record.log_params(items)
        status = "FAILED"
        try:
            yield record
            status = "FINISHED"
        finally:
            record.close(status)
        return
    if not store_path(cfg).exists():
        init_store(cfg)
    mlflow = MlflowOnThread(mlflow_module())
    mlflow.set_tracking_uri(cfg.logger.tracking_uri)
    mlflow.set_experiment(cfg.logger.experiments[stage])
    mlflow.start_run(run_name=run_name, tags=base_tags, nested=nested)
    status = "FAILED"  # what mlflow.start_run's context manager records on an exception
    try:
        for chunk in _chunks(list(items.items()), 90):
            mlflow.log_params(dict(chunk))
        yield mlflow
        status = "FINISHED"
    finally:
        mlflow.end_run(status=status)


def _chunks(items: list, n: int) -> Iterator[list]:
    for start in range(0, len(items), n):
        yield items[start:start + n]
