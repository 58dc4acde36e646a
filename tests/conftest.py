"""Shared fixtures: a package-scoped tiny config and a per-test copy in tmp_path."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf, open_dict

from giwt.config import compose_cfg

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session", autouse=True)
def one_torch_thread():
    """Tests train on one thread: on 2 shared cores, 2 threads are slower on small tensors."""
    import torch

    torch.set_num_threads(1)


@pytest.fixture(scope="package")
def cfg_global():
    """The tiny profile on the CPU with MLflow off: what every stage test starts from."""
    cfg = compose_cfg(["profile=tiny", "trainer.device=cpu", "logger.enabled=false"])
    return cfg


@pytest.fixture
def cfg(cfg_global, tmp_path):
    """A copy of the tiny config whose paths all point into ``tmp_path``."""
    cfg = OmegaConf.create(OmegaConf.to_container(cfg_global, resolve=True))
    with open_dict(cfg):
        cfg.paths.root_dir = str(tmp_path)
        cfg.paths.data_dir = str(tmp_path / "data")
        cfg.paths.results_dir = str(tmp_path / "results")
        cfg.paths.log_dir = str(tmp_path / "logs")
        cfg.paths.output_dir = str(tmp_path / "results" / "runs")
        cfg.paths.mlflow_dir = str(tmp_path / "results" / "mlflow")
        cfg.paths.mlflow_uri = f"sqlite:///{tmp_path}/results/mlflow/mlflow.db"
        cfg.logger.tracking_uri = cfg.paths.mlflow_uri
    yield cfg


@pytest.fixture
def repo_env(tmp_path):
    """Environment for subprocesses that run the repository's CLIs against tmp_path."""
    env = dict(os.environ)
    env["GIWT_ROOT"] = str(tmp_path)
    env["MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR"] = "false"
    return env


@pytest.fixture
def fake_training_run(tmp_path):
    """Writes a training run's metrics.json and test_predictions.npz (what Table I reads):
    ``correct`` is the 0/1 outcome per test graph; returns the metrics path.
    """
    import json

    import numpy as np

    from giwt.train.predictions import write_predictions

    def write(model: str, dataset: str, seed: int, correct) -> str:
        correct = np.asarray(correct, dtype=np.uint8)
        run = tmp_path / "runs" / dataset / model / f"seed{seed}"
        run.mkdir(parents=True, exist_ok=True)
        label = (np.arange(len(correct)) % 2).astype(np.uint8)
        predicted = np.where(correct == 1, label, 1 - label).astype(np.uint8)
        write_predictions(
            run / "test_predictions.npz",
            {
                "index": np.arange(len(correct)),
                "label": label,
                "predicted": predicted,
                "correct": correct,
                "scene_seed": np.arange(len(correct)) // 4,
            },
        )
        (run / "metrics.json").write_text(
            json.dumps(
                {
                    "dataset": dataset,
                    "model": model,
                    "seed": seed,
                    "test_acc": float(correct.mean()),
                }
            )
        )
        return str(run / "metrics.json")

    return write


def snakemake(args, tmp_path, env, timeout=600) -> subprocess.CompletedProcess:
    """Run snakemake on the repository's Snakefile with tmp_path as working directory."""
    cmd = [sys.executable, "-m", "snakemake", "-s", str(ROOT / "Snakefile"), "-d", str(tmp_path)]
    return subprocess.run(
        [*cmd, *args], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=timeout
    )


@pytest.fixture(scope="session")
def tiny_dry_run(tmp_path_factory):
    """``snakemake -n -p TARGET`` at tiny in an empty directory, run once a session for each
    target: the scheduling tests read its job table, job listing and printed commands.
    """
    runs: dict[str, subprocess.CompletedProcess] = {}

    def dry_run(target: str) -> subprocess.CompletedProcess:
        if target not in runs:
            work = tmp_path_factory.mktemp(f"dry_run_{target}")
            env = dict(
                os.environ, GIWT_ROOT=str(work), MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR="false"
            )
            out = snakemake(["-n", "-p", target, "--config", "profile=tiny"], work, env)
            assert out.returncode == 0, out.stderr[-3000:]
            runs[target] = out
        return runs[target]

    return dry_run


def job_counts(out: subprocess.CompletedProcess) -> dict[str, int]:
    """Rule -> job count, from the job table that a dry run prints."""
    rows = (line.split() for line in out.stdout.splitlines())
    return {r[0]: int(r[1]) for r in rows if len(r) == 2 and r[1].isdigit()}


def skip_or_fail(reason: str, require_var: str) -> None:
    """Skip with ``reason``, or fail when ``require_var=1`` (CI sets it, so that a missing
    service can never pass as a silent skip).
    """
    if os.environ.get(require_var) == "1":
        pytest.fail(f"{reason}; {require_var}=1 forbids skipping these tests")
    pytest.skip(reason)


def with_values(cfg, **values):
    """A copy of ``cfg`` with dotted keys (``__`` for dots) set."""
    out = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))
    with open_dict(out):
        for key, value in values.items():
            OmegaConf.update(out, key.replace("__", "."), value)
    return out


def graph_meta(y) -> dict:
    """Per-graph store metadata for hand-built graphs: labels ``y``, graph g on map g."""
    import numpy as np

    n = len(y)
    return {
        "y": np.asarray(y).astype(np.int64),
        "path_length": np.ones(n, dtype=np.float32),
        "scene_seed": np.arange(n, dtype=np.int64),
        "scene_index": np.arange(n, dtype=np.int64),
        "snapshot": np.zeros(n, dtype=np.int64),
        "robot": np.zeros(n, dtype=np.int64),
        "pos": np.zeros((n, 2), dtype=np.float32),
        "goal": np.ones((n, 2), dtype=np.float32),
    }
