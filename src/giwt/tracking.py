"""MLflow helpers every stage uses: one local SQLite store, an experiment per stage.

See docs/design.md#experiments-and-outputs and docs/design.md#tool-pitfalls.

The store is created once by :func:`init_store` (Snakemake's ``mlflow_init`` rule) before
parallel jobs start, because several processes creating a fresh SQLite store race. The
experiments carry the tags that make ``mlflow ui`` open them as model training with a saved
runs-table view (``logger.ui``); training runs log their splits as dataset inputs
(:mod:`giwt.train.tracking`). Every tracked entry point runs through :func:`tracked_call`;
with ``logger.defer`` a run is recorded as data (:mod:`giwt.recorded_run`) and logged later.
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
from collections.abc import Callable, Iterable, Iterator, Mapping
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, TypeVar

from omegaconf import DictConfig, OmegaConf

from giwt.config import reads
from giwt.recorded_run import RunRecord, pending_dir, split_summary

log = logging.getLogger(__name__)
T = TypeVar("T")  # what a tracked call returns

#: Experiment tag the MLflow UI reads for an experiment's kind (``logger.ui.experiment_kind``).
KIND_TAG = "mlflow.experimentKind"
#: Prefix of the experiment tags holding saved runs-table views (MLflow 3.18 JS bundle).
VIEW_TAG_PREFIX = "mlflow.sharedViewState."
#: The package's sources: every run's ``git_commit`` tag is the commit of their checkout.
SOURCE_DIR = Path(__file__).parent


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
    return Path(uri[len("sqlite:///") :])


def artifact_root(cfg: DictConfig) -> str:
    """Artifact location beside the store (plain files, readable without a server)."""
    return (store_path(cfg).parent / "artifacts").resolve().as_uri()


@reads()
def init_store(cfg: DictConfig) -> list[str]:
    """Create the store and one experiment per stage with its UI tags; idempotent (an
    existing experiment gets missing or changed UI tags). Returns experiment ids.
    """
    mlflow = mlflow_module()
    store_path(cfg).parent.mkdir(parents=True, exist_ok=True)
    mlflow.set_tracking_uri(cfg.logger.tracking_uri)
    client = mlflow.MlflowClient()
    ids = []
    for stage, name in cfg.logger.experiments.items():
        tags = experiment_tags(cfg, stage)
        exp = client.get_experiment_by_name(name)
        if exp is None:
            ids.append(
                client.create_experiment(
                    name, artifact_location=f"{artifact_root(cfg)}/{stage}", tags=tags
                )
            )
            continue
        ids.append(exp.experiment_id)
        for key, value in tags.items():
            if not _same_tag(exp.tags.get(key), value):
                client.set_experiment_tag(exp.experiment_id, key, value)
    return ids


def experiment_tags(cfg: DictConfig, stage: str) -> dict[str, str]:
    """Tags of a stage's experiment: the stage, the UI's experiment kind (model training, so
    ``mlflow ui`` opens the runs table, not the GenAI trace page) and the stage's saved view.
    """
    ui = cfg.logger.ui
    tags = {"stage": stage, KIND_TAG: str(ui.experiment_kind)}
    if stage in ui.views:
        tags[VIEW_TAG_PREFIX + view_key(stage)] = json.dumps(
            {
                "name": str(ui.views[stage].name),
                "createdAt": int(time.time() * 1000),
                "state": json.dumps(view_state(ui.views[stage]), sort_keys=True),
            }
        )
    return tags


def view_key(stage: str) -> str:
    """Key of a stage's saved view (``?viewStateShareKey=<key>`` in a UI link)."""
    return f"giwt-{stage}"


def view_state(view: Mapping | DictConfig) -> dict[str, Any]:
    """Runs-table state of a saved view, as MLflow 3.18's UI stores it: columns
    (``<type>.`<key>```), the sort, and grouping by tags with the mean of each metric.
    """
    unknown = set(view) - {"name", "group_by", "tags", "metrics", "order_by"}
    if unknown:
        raise ValueError(f"logger.ui.views: unknown field(s) {sorted(unknown)}")
    columns = (
        ["attributes.`Dataset`"]
        + [f"tags.`{t}`" for t in view.tags]
        + [f"metrics.`{m}`" for m in view.metrics]
    )
    return {
        "selectedColumns": columns,
        "orderByKey": f"metrics.`{view.order_by}`",
        "orderByAsc": False,
        "groupBy": {
            "aggregateFunction": "average",
            "groupByKeys": [{"mode": "tag", "groupByData": str(t)} for t in view.group_by],
        },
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
    navigation from the browser's ``workflowType`` (URL, else local storage, else GenAI).
    """
    url = f"{base_url.rstrip('/')}/#/experiments/{experiment_id}/runs?workflowType=machine_learning"
    if stage in cfg.logger.ui.views:
        url += f"&viewStateShareKey={view_key(stage)}"
    return url


def split_dataset(
    path: str | os.PathLike,
    name: str,
    digest: str | None = None,
    profile: Mapping[str, int] | None = None,
) -> Any:
    """An MLflow dataset for one split file; its digest and counts are
    :func:`giwt.recorded_run.split_summary`'s unless given (a recorded run summarised them
    when it ran).
    """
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


def git_state(source_dir: str | os.PathLike = SOURCE_DIR, dirty: bool = True) -> dict[str, Any]:
    """HEAD commit of the checkout holding ``source_dir`` and, with ``dirty``, whether its
    tree has changes; ``None`` for what git cannot tell (no git, not a checkout: a tarball).
    """

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(source_dir), *args],
            capture_output=True,
            text=True,
            check=True,
            timeout=60,
        ).stdout

    try:
        commit = git("rev-parse", "HEAD").strip()
        changed = bool(git("status", "--porcelain").strip()) if dirty else None
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit, "dirty": changed}


@contextlib.contextmanager
def mlflow_run(
    cfg: DictConfig,
    stage: str,
    run_name: str,
    params: Mapping | None = None,
    tags: Mapping | None = None,
    nested: bool = False,
) -> Iterator[Any]:
    """Open an MLflow run in the stage's experiment; yields the ``mlflow`` module, its calls
    run on the MLflow thread (:class:`MlflowOnThread`), or None when ``logger.enabled`` is
    false, so callers can skip logging.
    """
    if not cfg.logger.enabled:
        yield None
        return
    commit = git_state(dirty=False)["commit"] or "unknown"
    base_tags = {"stage": stage, "profile": str(cfg.get("profile", "")), "git_commit": commit}
    base_tags.update({k: str(v) for k, v in (tags or {}).items()})
    items = {k: (str(v)[:6000]) for k, v in flatten(params).items()} if params else {}
    if cfg.logger.defer and not nested:  # the workflow logs the record when it ends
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
        yield items[start : start + n]


def numeric_values(summary: Mapping[str, Any]) -> dict[str, float]:
    """The int and float values of a summary as floats (bools and the rest left out): what a
    stage's summary logs as metrics.
    """
    return {
        k: float(v)
        for k, v in summary.items()
        if isinstance(v, (int, float)) and not isinstance(v, bool)
    }


def tracked_call(
    cfg: DictConfig,
    stage: str,
    run_name: str,
    params: Mapping | None,
    tags: Mapping | None,
    call: Callable[[], T],
    metrics: Callable[[T], Mapping[str, float]] = numeric_values,
    artifacts: Iterable[str | os.PathLike] = (),
) -> T:
    """``call()`` as an MLflow run of the stage (:func:`mlflow_run`): then, when logging is
    on, ``metrics(result)`` (default: the result's numeric values) as metrics, unless empty,
    and the ``artifacts`` files; returns the result.
    """
    with mlflow_run(cfg, stage, run_name, params, tags) as mlflow:
        result = call()
        if mlflow is not None:
            values = metrics(result)
            if values:
                mlflow.log_metrics(values)
            for path in artifacts:
                mlflow.log_artifact(str(path))
    return result
