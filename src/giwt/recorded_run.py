"""One MLflow run that a job records as data instead of logging it (``logger.defer``).

A :class:`RunRecord` takes the calls a stage makes on the ``mlflow`` module and writes them,
as JSON, under :func:`pending_dir`; :func:`giwt.run_records.log_pending` logs the records
into the store. This module imports neither that one nor :mod:`giwt.tracking`, so both can
import it (docs/design.md#experiments-and-outputs).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
import uuid
import zipfile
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


def pending_dir(cfg: DictConfig) -> Path:
    """Where jobs leave their run records until the workflow logs them."""
    return Path(cfg.paths.mlflow_dir) / "pending"


def split_summary(path: str | os.PathLike) -> tuple[str, dict[str, int]]:
    """Digest and graph/node counts of one split file, from its metadata only: the digest
    hashes the zip members' CRC-32s and sizes (np.savez stores them), the counts come from
    ``node_ptr``; the maps are never read.
    """
    import numpy as np

    with zipfile.ZipFile(path) as zf:
        members = sorted((i.filename, i.CRC, i.file_size) for i in zf.infolist())
    digest = hashlib.sha256(json.dumps(members).encode()).hexdigest()[:16]
    with np.load(path) as z:
        ptr = z["node_ptr"]
    return digest, {"graphs": int(len(ptr) - 1), "nodes": int(ptr[-1]) if len(ptr) else 0}


def _now_ms() -> int:
    return int(time.time() * 1000)


class RunRecord:
    """One MLflow run recorded as data: the subset of the ``mlflow`` module's calls that the
    stages make (``log_params``, ``log_metrics``, ``log_artifact``, split inputs).
    """

    def __init__(
        self, experiment: str, run_name: str, tags: Mapping[str, str], directory: str | os.PathLike
    ) -> None:
        self.key = uuid.uuid4().hex
        self.directory = Path(directory)
        self.data: dict[str, Any] = {
            "format": FORMAT,
            "key": self.key,
            "experiment": str(experiment),
            "run_name": str(run_name),
            "tags": {**{str(k): str(v) for k, v in tags.items()}, KEY_TAG: self.key},
            "start_ms": _now_ms(),
            "end_ms": None,
            "status": None,
            "params": {},
            "metrics": [],
            "inputs": [],
            "artifacts": [],
        }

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
        self.data["metrics"] += [[str(k), float(v), int(step or 0), ts] for k, v in metrics.items()]

    def log_artifact(self, path: str | os.PathLike) -> None:
        """Copy a file now (a later job may replace it) and record it."""
        self.artifact_dir.mkdir(parents=True, exist_ok=True)
        copy = self.artifact_dir / Path(path).name
        shutil.copyfile(path, copy)
        self.data["artifacts"].append(copy.name)

    def log_split_input(self, path: str | os.PathLike, name: str, context: str) -> None:
        """Record a split file as a dataset input, summarised now (digest and counts)."""
        digest, profile = split_summary(path)
        self.data["inputs"].append(
            {
                "path": str(Path(path).resolve()),
                "name": name,
                "context": context,
                "digest": digest,
                "profile": profile,
            }
        )

    def reference(self) -> dict[str, str]:
        """What a job's metrics file keeps to find its run (the run id is made when logged)."""
        return {"mlflow_run_key": self.key}

    def close(self, status: str) -> Path:
        """Write the record (atomically) with its end time and status; returns its path."""
        self.data.update(status=status, end_ms=_now_ms())
        path = self.directory / f"{self.data['start_ms']}-{self.key}.json"
        write_json(path, self.data)
        return path
