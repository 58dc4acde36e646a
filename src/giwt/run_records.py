"""MLflow runs kept as plain JSON records by the workflow's jobs and logged in one process.

Importing MLflow and opening its SQLite store costs a job about 5 s, far more than most jobs
compute at small profiles. With ``logger.defer`` (set by the workflow) a job writes its run,
with the same params, tags, metrics (steps and times), dataset inputs and artifacts, as a
record under ``<paths.mlflow_dir>/pending``; the Snakemake process logs every record into the
store when the workflow ends (``onsuccess`` and ``onerror``), paying the import once. A
record is data: it is read as JSON and checked field by field, never executed. Jobs write
records with :class:`giwt.recorded_run.RunRecord`; this module reads and logs them.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from giwt.recorded_run import FORMAT, KEY_TAG, STATUSES, pending_dir
from giwt.tracking import init_store, mlflow_module, split_dataset, store_path


class RecordError(ValueError):
    """A run record that cannot be logged; the message names the file and the field."""


def read_record(path: str | os.PathLike) -> dict[str, Any]:
    """A record file, parsed as JSON and checked; :class:`RecordError` names what is wrong."""
    try:
        rec = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise RecordError(f"MLflow run record {path}: not readable JSON ({err})") from err
    if not isinstance(rec, dict):
        raise RecordError(f"MLflow run record {path}: not a JSON object")
    if rec.get("format") != FORMAT:
        raise RecordError(
            f"MLflow run record {path}: field format={rec.get('format')!r}, expected {FORMAT}"
        )
    kinds = {
        "key": str,
        "experiment": str,
        "run_name": str,
        "tags": dict,
        "start_ms": int,
        "end_ms": int,
        "status": str,
        "params": dict,
        "metrics": list,
        "inputs": list,
        "artifacts": list,
    }
    for field, kind in kinds.items():
        if not isinstance(rec.get(field), kind):
            raise RecordError(
                f"MLflow run record {path}: field {field}={rec.get(field)!r} "
                f"must be a {kind.__name__}"
            )
    if rec["status"] not in STATUSES:
        raise RecordError(
            f"MLflow run record {path}: field status={rec['status']!r} must be one of {STATUSES}"
        )
    for row in rec["metrics"]:
        if not (
            isinstance(row, list)
            and len(row) == 4
            and isinstance(row[0], str)
            and all(isinstance(v, (int, float)) for v in row[1:])
        ):
            raise RecordError(
                f"MLflow run record {path}: metric {row!r} must be [name, value, step, time]"
            )
    for name in rec["artifacts"]:
        if not isinstance(name, str) or Path(name).name != name:
            raise RecordError(f"MLflow run record {path}: artifact {name!r} must be a file name")
    return rec


def log_pending(cfg: DictConfig) -> int:
    """Log every pending record into the store, oldest first, then remove it; returns the
    number logged. Unreadable records are left in place and named in one error at the end.
    """
    directory = pending_dir(cfg)
    files = sorted(directory.glob("*.json")) if directory.is_dir() else []
    if not files:
        return 0
    mlflow = mlflow_module()
    if not store_path(cfg).exists():
        init_store(cfg)
    client = mlflow.MlflowClient(cfg.logger.tracking_uri)
    logged, errors = 0, []
    for path in files:
        try:
            rec = read_record(path)
            _log_record(cfg, client, path, rec)
        except RecordError as err:
            errors.append(str(err))
            continue
        path.unlink()
        shutil.rmtree(directory / rec["key"], ignore_errors=True)
        logged += 1
    if errors:
        raise RecordError("; ".join(errors))
    return logged


def _log_record(cfg: DictConfig, client: Any, path: Path, rec: dict[str, Any]) -> None:
    """Create the run of the record read from ``path`` with everything it holds; an
    experiment missing from the store is made by :func:`giwt.tracking.init_store`.
    """
    from mlflow.entities import DatasetInput, InputTag, Metric, Param
    from mlflow.utils.mlflow_tags import MLFLOW_DATASET_CONTEXT

    exp = client.get_experiment_by_name(rec["experiment"])
    if exp is None:
        init_store(cfg)
        exp = client.get_experiment_by_name(rec["experiment"])
    if exp is None:
        raise RecordError(
            f"MLflow run record {path}: field experiment={rec['experiment']!r} is not "
            f"one of logger.experiments {sorted(cfg.logger.experiments.values())}"
        )
    exp_id = exp.experiment_id
    for old in client.search_runs([exp_id], f"tags.`{KEY_TAG}` = '{rec['key']}'"):
        client.delete_run(old.info.run_id)  # a log of this record cut short: redo it whole
    run_id = client.create_run(
        exp_id, start_time=rec["start_ms"], tags=rec["tags"], run_name=rec["run_name"]
    ).info.run_id
    params = [Param(k, v) for k, v in rec["params"].items()]
    for start in range(0, len(params), 100):
        client.log_batch(run_id, params=params[start : start + 100])
    metrics = [Metric(k, float(v), int(ts), int(step)) for k, v, step, ts in rec["metrics"]]
    for start in range(0, len(metrics), 1000):
        client.log_batch(run_id, metrics=metrics[start : start + 1000])
    inputs = [
        DatasetInput(
            dataset=split_dataset(
                i["path"], i["name"], i["digest"], i["profile"]
            )._to_mlflow_entity(),
            tags=[InputTag(key=MLFLOW_DATASET_CONTEXT, value=i["context"])],
        )
        for i in rec["inputs"]
    ]
    if inputs:
        client.log_inputs(run_id, datasets=inputs)
    for name in rec["artifacts"]:
        client.log_artifact(run_id, str(path.parent / rec["key"] / name))
    client.set_terminated(run_id, status=rec["status"], end_time=rec["end_ms"])
