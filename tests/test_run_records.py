"""Recorded MLflow runs: a run recorded by a job and logged later equals the run logged as it
happened; a log cut short is redone, not doubled; a bad record is named and kept.
"""

from __future__ import annotations

import json

import pytest
from omegaconf import open_dict

from giwt.bench.train import synthetic_store
from giwt.recorded_run import KEY_TAG, pending_dir
from giwt.run_records import RecordError, log_pending, read_record
from giwt.tracking import mlflow_run
from giwt.train.tracking import log_split_inputs, split_files


@pytest.fixture
def mcfg(cfg):
    """The tiny config with MLflow on and one split file of each kind for ds4."""
    with open_dict(cfg):
        cfg.logger.enabled = True
        cfg.data.datasets = ["ds4"]
    for k, files in enumerate(split_files(cfg).values()):
        files[0].parent.mkdir(parents=True, exist_ok=True)
        synthetic_store(5 + k, 3, 11, 2.5, seed=k).save(files[0])
    return cfg


def _client(cfg):
    from mlflow import MlflowClient

    return MlflowClient(cfg.logger.tracking_uri)


def _one_run(cfg, tmp_path, name, fail=False):
    """The calls a stage makes, inside mlflow_run (recorded or direct by logger.defer)."""
    artifact = tmp_path / name / "notes.txt"
    artifact.parent.mkdir(exist_ok=True)
    artifact.write_text("artifact body\n")
    with mlflow_run(
        cfg, "train", name, params={"a": 1, "b": {"c": "x"}}, tags={"model": "giwt"}
    ) as mlflow:
        log_split_inputs(mlflow, cfg)
        for step in range(3):
            mlflow.log_metrics({"val_acc": 0.5 + step / 10, "loss": 1.0 / (step + 1)}, step=step)
        mlflow.log_metrics({"test_acc": 0.75})
        mlflow.log_artifact(str(artifact))
        if fail:
            raise RuntimeError("boom")


def _view(cfg, run):
    """Everything a researcher compares of a run, without its ids and times."""
    client = _client(cfg)
    system = {k for k in run.data.tags if k.startswith("mlflow.") and k != "mlflow.runName"}
    tags = {k: v for k, v in run.data.tags.items() if k not in system | {KEY_TAG}}
    history = {
        k: [(m.step, m.value) for m in client.get_metric_history(run.info.run_id, k)]
        for k in run.data.metrics
    }
    inputs = sorted(
        (d.dataset.name, d.dataset.digest, d.dataset.profile, [t.value for t in d.tags])
        for d in run.inputs.dataset_inputs
    )
    artifacts = sorted(a.path for a in client.list_artifacts(run.info.run_id))
    return {
        "status": run.info.status,
        "params": run.data.params,
        "tags": tags,
        "history": history,
        "inputs": inputs,
        "artifacts": artifacts,
    }


def _runs(cfg, name):
    client = _client(cfg)
    exp = client.get_experiment_by_name(cfg.logger.experiments.train)
    return client.search_runs([exp.experiment_id], f"attributes.run_name = '{name}'")


@pytest.mark.parametrize("fail", [False, True], ids=["finished", "failed"])
def test_recorded_run_equals_the_direct_one(mcfg, tmp_path, fail):
    """The same calls, recorded then logged, give the run that direct logging gives."""
    with pytest.raises(RuntimeError) if fail else _nothing():
        _one_run(mcfg, tmp_path, "direct", fail)
    with open_dict(mcfg):
        mcfg.logger.defer = True
    with pytest.raises(RuntimeError) if fail else _nothing():
        _one_run(mcfg, tmp_path, "recorded", fail)
    assert not _runs(mcfg, "recorded")  # nothing reaches the store before the log
    assert log_pending(mcfg) == 1
    [direct], [recorded] = _runs(mcfg, "direct"), _runs(mcfg, "recorded")
    want, got = _view(mcfg, direct), _view(mcfg, recorded)
    want["tags"]["mlflow.runName"] = "recorded"
    assert got == want
    assert got["status"] == ("FAILED" if fail else "FINISHED")
    assert len(got["inputs"]) == 3 and got["history"]["val_acc"] == [(0, 0.5), (1, 0.6), (2, 0.7)]
    assert not list(pending_dir(mcfg).iterdir())  # records and artifact copies removed
    assert recorded.info.start_time <= recorded.info.end_time


def test_a_log_cut_short_is_redone_once(mcfg, tmp_path):
    """A record whose run reached the store before the log stopped is logged again whole:
    one run with its key, not two.
    """
    with open_dict(mcfg):
        mcfg.logger.defer = True
    _one_run(mcfg, tmp_path, "cut")
    [path] = pending_dir(mcfg).glob("*.json")
    kept = path.read_text()
    log_pending(mcfg)
    path.write_text(kept)  # as if the log had stopped before removing the record
    (pending_dir(mcfg) / json.loads(kept)["key"]).mkdir()
    (pending_dir(mcfg) / json.loads(kept)["key"] / "notes.txt").write_text("artifact body\n")
    assert log_pending(mcfg) == 1
    [run] = _runs(mcfg, "cut")
    assert run.data.tags[KEY_TAG] == json.loads(kept)["key"]


def test_bad_record_is_named_and_kept(mcfg, tmp_path):
    """A malformed record stops nothing else: the good ones are logged, the bad one stays
    and the error names its file and field.
    """
    with open_dict(mcfg):
        mcfg.logger.defer = True
    _one_run(mcfg, tmp_path, "good")
    bad = pending_dir(mcfg) / "0-bad.json"
    bad.write_text(json.dumps({"format": 1, "key": "k", "experiment": "giwt-train"}))
    garbage = pending_dir(mcfg) / "1-garbage.json"
    garbage.write_text("{not json")
    with pytest.raises(RecordError) as err:
        log_pending(mcfg)
    assert "0-bad.json" in str(err.value) and "run_name" in str(err.value)
    assert "1-garbage.json" in str(err.value) and "JSON" in str(err.value)
    assert bad.exists() and garbage.exists() and len(_runs(mcfg, "good")) == 1


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("status", "RUNNING", "status='RUNNING'"),
        ("artifacts", ["../../etc/passwd"], "must be a file name"),
        ("metrics", [["m", "1", 0, 0]], "[name, value, step, time]"),
        ("format", 2, "format=2"),
    ],
)
def test_record_fields_are_checked(mcfg, tmp_path, field, value, words):
    """Each field of a record is checked before anything is logged, by name."""
    with open_dict(mcfg):
        mcfg.logger.defer = True
    _one_run(mcfg, tmp_path, "checked")
    [path] = pending_dir(mcfg).glob("*.json")
    rec = json.loads(path.read_text())
    rec[field] = value
    path.write_text(json.dumps(rec))
    with pytest.raises(RecordError, match=f"{path.name}.*{__import__('re').escape(words)}"):
        read_record(path)


def test_a_missing_experiment_is_made_by_init_store(mcfg, tmp_path):
    """A store without the record's experiment gets it as init_store makes it (UI tags and
    artifact location); a record of an experiment the config does not name is kept.
    """
    from giwt.tracking import KIND_TAG, artifact_root, store_path

    store_path(mcfg).parent.mkdir(parents=True)
    _client(mcfg).search_experiments()  # a bare store: only MLflow's Default experiment
    with open_dict(mcfg):
        mcfg.logger.defer = True
    _one_run(mcfg, tmp_path, "late")
    stray = pending_dir(mcfg) / "0-stray.json"
    [path] = pending_dir(mcfg).glob("*.json")
    stray.write_text(json.dumps(json.loads(path.read_text()) | {"experiment": "not-a-stage"}))
    with pytest.raises(RecordError, match="0-stray.json.*experiment='not-a-stage'"):
        log_pending(mcfg)
    exp = _client(mcfg).get_experiment_by_name(mcfg.logger.experiments.train)
    assert exp.tags[KIND_TAG] == str(mcfg.logger.ui.experiment_kind)
    assert exp.artifact_location == f"{artifact_root(mcfg)}/train"
    assert len(_runs(mcfg, "late")) == 1 and stray.exists() and not path.exists()
    assert _client(mcfg).get_experiment_by_name("not-a-stage") is None


def test_nothing_pending_imports_nothing(cfg):
    """With no record, the log is a no-op (a workflow without MLflow runs pays nothing)."""
    assert log_pending(cfg) == 0


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False
