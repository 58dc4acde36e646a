"""MLflow runs kept as plain JSON records by the workflow's jobs and logged in one process.

Importing MLflow and opening its SQLite store costs a job about 5 s, far more than most jobs
compute at small profiles. With ``logger.defer`` (set by the workflow) a job writes its run,
with the same params, tags, metrics (steps and times), dataset inputs and artifacts, as a
record under ``<paths.mlflow_dir>/pending``; the Snakemake process logs every record into the
store when the workflow ends (``onsuccess`` and ``onerror``), paying the import once. A
record is data: it is read as JSON and checked field by field, never executed.
"""

from __future__ import annotations

import json
import os
import shutil
import time
import uuid
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from giwt.utils import write_json

#: Version of the record layout; a record of another version is refused by name.
FORMAT = 1
#: Tag that identifies a recorded run in the store (a log cut short is redone, not doubled).
KEY_TAG = "giwt.run_key"
STATUSES = ("FINISHED", "FAILED")


class RecordError(ValueError):
    """A run record that cannot be logged; the message names the file and the field."""


def pending_dir(cfg: DictConfig) -> Path:
    """Where jobs leave their run records until the workflow logs them."""
    return Path(cfg.paths.mlflow_dir) / "pending"


def _now_ms() -> int:
    return int(time.time() * 1000)


class RunRecord:
    """One MLflow run recorded as data: the subset of the ``mlflow`` module's calls that the
    stages make (``log_params``, ``log_metrics``, ``log_artifact``, split inputs)."""

    def __init__(self, experiment: str, run_name: str, tags: Mapping[str, str],
                 directory: str | os.PathLike) -> None:
        self.key = uuid.uuid4().hex
        self.directory = Path(directory)
        self.data: dict[str, Any] = {
            "format": FORMAT, "key": self.key, "experiment": str(experiment),
            "run_name": str(run_name), "tags": {**{str(k): str(v) for k, v in tags.items()},
                                                KEY_TAG: self.key},
            "start_ms": _now_ms(), "end_ms": None, "status": None, "params": {},
            "metrics": [], "inputs": [], "artifacts": []}

    @property
    def artifact_dir(self) -> Path:
        """The copies of the run's artifacts, taken when they are logged."""
        return self.directory / self.key

    def log_params(self, params: Mapping[str, Any]) -> None:
        """Record params as strings, as MLflow stores them."""
        self.data["params"].update({str(k): str(v) for k, v in params.items()})

    def log_metrics(self, metrics: Mapping[str, float], step: int | None = None) -> None:
        """Record metric values with their step and the time they were logged."""
        ts = _now_ms()
        self.data["metrics"] += [[str(k), float(v), int(step or 0), ts]
                                 for k, v in metrics.items()]

    def log_artifact(self, path: str | os.PathLike) -> None:
        """Copy a file now (a later job may replace it) and record it."""
        self.artifact_dir.mkdir(parents=True, exist_ok=True)
        copy = self.artifact_dir / Path(path).name
        shutil.copyfile(path, copy)
        self.data["artifacts"].append(copy.name)

    def log_split_input(self, path: str | os.PathLike, name: str, context: str) -> None:
        """Record a split file as a dataset input, summarised now (digest and counts)."""
        from giwt.tracking import split_summary

        digest, profile = split_summary(path)
        self.data["inputs"].append({"path": str(Path(path).resolve()), "name": name,
                                    "context": context, "digest": digest, "profile": profile})

    def reference(self) -> dict[str, str]:
        """What a job's metrics file keeps to find its run (the run id is made when logged)."""
        return {"mlflow_run_key": self.key}

    def close(self, status: str) -> Path:
        """Write the record (atomically) with its end time and status; returns its path."""
        self.data.update(status=status, end_ms=_now_ms())
        path = self.directory / f"{self.data['start_ms']}-{self.key}.json"
        write_json(path, self.data)
        return path


def read_record(path: str | os.PathLike) -> dict[str, Any]:
    """A record file, parsed as JSON and checked; :class:`RecordError` names what is wrong."""
    try:
        rec = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise RecordError(f"MLflow run record {path}: not readable JSON ({err})") from err
    if not isinstance(rec, dict):
        raise RecordError(f"MLflow run record {path}: not a JSON object")
    if rec.get("format") != FORMAT:
        raise RecordError(f"MLflow run record {path}: field format={rec.get('format')!r}, "
                          f"expected {FORMAT}")
    kinds = {"key": str, "experiment": str, "run_name": str, "tags": dict, "start_ms": int,
             "end_ms": int, "status": str, "params": dict, "metrics": list, "inputs": list,
             "artifacts": list}
    for field, kind in kinds.items():
        if not isinstance(rec.get(field), kind):
            raise RecordError(f"MLflow run record {path}: field {field}={rec.get(field)!r} "
                              f"must be a {kind.__name__}")
    if rec["status"] not in STATUSES:
        raise RecordError(f"MLflow run record {path}: field status={rec['status']!r} must be "
                          f"one of {STATUSES}")
    for row in rec["metrics"]:
        if not (isinstance(row, list) and len(row) == 4 and isinstance(row[0], str)
                and all(isinstance(v, (int, float)) for v in row[1:])):
            raise RecordError(f"MLflow run record {path}: metric {row!r} must be "
                              "[name, value, step, time]")
    for name in rec["artifacts"]:
        if not isinstance(name, str) or Path(name).name != name:
            raise RecordError(f"MLflow run record {path}: artifact {name!r} must be a file name")
    return rec


def log_pending(cfg: DictConfig) -> int:
    """Log every pending record into the store, oldest first, then remove it; returns the
    number logged. Unreadable records are left in place and named in one error at the end."""
    directory = pending_dir(cfg)
    files = sorted(directory.glob("*.json")) if directory.is_dir() else []
    if not files:
        return 0
    from giwt.tracking import init_store, mlflow_module, store_path

    mlflow = mlflow_module()
    if not store_path(cfg).exists():
        init_store(cfg)
    client = mlflow.MlflowClient(cfg.logger.tracking_uri)
    logged, errors = 0, []
    for path in files:
        try:
            rec = read_record(path)
        except RecordError as err:
            errors.append(str(err))
            continue
        _log_record(client, rec, directory / rec["key"])
        path.unlink()
        shutil.rmtree(directory / rec["key"], ignore_errors=True)
        logged += 1
    if errors:
        raise RecordError("; ".join(errors))
    return logged


def _log_record(client: Any, rec: dict[str, Any], artifact_dir: Path) -> None:
    """Create the record's run in its experiment with everything it holds."""
    from mlflow.entities import DatasetInput, InputTag, Metric, Param
    from mlflow.utils.mlflow_tags import MLFLOW_DATASET_CONTEXT

    from giwt.tracking import split_dataset

    exp = client.get_experiment_by_name(rec["experiment"])
    exp_id = exp.experiment_id if exp is not None else client.create_experiment(
        rec["experiment"])
    for old in client.search_runs([exp_id], f"tags.`{KEY_TAG}` = '{rec['key']}'"):
        client.delete_run(old.info.run_id)  # a log of this record cut short: redo it whole
    run_id = client.create_run(exp_id, start_time=rec["start_ms"], tags=rec["tags"],
                               run_name=rec["run_name"]).info.run_id
    params = [Param(k, v) for k, v in rec["params"].items()]
    for start in range(0, len(params), 100):
        client.log_batch(run_id, params=params[start:start + 100])
    metrics = [Metric(k, float(v), int(ts), int(step)) for k, v, step, ts in rec["metrics"]]
    for start in range(0, len(metrics), 1000):
        client.log_batch(run_id, metrics=metrics[start:start + 1000])
    inputs = [DatasetInput(dataset=split_dataset(i["path"], i["name"], i["digest"],
                                                 i["profile"])._to_mlflow_entity(),
                           tags=[InputTag(key=MLFLOW_DATASET_CONTEXT, value=i["context"])])
              for i in rec["inputs"]]
    if inputs:
        client.log_inputs(run_id, datasets=inputs)
    for name in rec["artifacts"]:
        client.log_artifact(run_id, str(artifact_dir / name))
    client.set_terminated(run_id, status=rec["status"], end_time=rec["end_ms"])
