"""MLflow as a researcher compares runs: experiments open as model training with a saved
view, training runs carry their splits as dataset inputs and one ``cell`` tag per Table I cell.
"""

from __future__ import annotations

import json
import shutil
import statistics
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import skip_or_fail
from omegaconf import OmegaConf, open_dict

from giwt.config import compose_cfg
from giwt.data.dataset import dataset_dir
from giwt.data.generate import generate_scenes, generate_shard, merge_shards
from giwt.data.store import GraphStore
from giwt.tracking import (
    KIND_TAG,
    VIEW_TAG_PREFIX,
    init_store,
    mlflow_run,
    split_dataset,
    view_key,
)
from giwt.train import train
from giwt.train.tracking import cell_tags

ROOT = Path(__file__).resolve().parents[1]


def _ui_bundle() -> str:
    """The MLflow UI's JavaScript (the installed package's build), or skip."""
    import mlflow

    js = Path(mlflow.__file__).parent / "server" / "js" / "build" / "static" / "js"
    files = sorted(js.glob("*.js")) if js.is_dir() else []
    if not files:
        pytest.skip("this MLflow install ships no UI bundle")
    return "\n".join(f.read_text(errors="ignore") for f in files)


def _client(cfg):
    from mlflow import MlflowClient

    return MlflowClient(cfg.logger.tracking_uri)


@pytest.fixture
def mcfg(cfg):
    """The tiny config with MLflow on, its store in tmp_path."""
    with open_dict(cfg):
        cfg.logger.enabled = True
    return cfg


class TestExperiments:
    """Every experiment the project creates opens as model training, with a saved view."""

    def test_kind_is_the_uis_model_training_value(self, mcfg):
        """The experimentKind tag holds the value the installed UI names model training."""
        init_store(mcfg)
        bundle = _ui_bundle()
        assert f'"{KIND_TAG}"' in bundle
        assert 'CUSTOM_MODEL_DEVELOPMENT="custom_model_development"' in bundle
        exps = {e.name: e for e in _client(mcfg).search_experiments()}
        for stage, name in mcfg.logger.experiments.items():
            assert exps[name].tags[KIND_TAG] == "custom_model_development", name
            assert exps[name].tags["stage"] == stage

    def test_saved_view_is_what_the_ui_reads(self, mcfg):
        """The train view is a saved-view envelope whose state groups by cell and shows
        dataset and test accuracy; its keys are ones the UI restores.
        """
        init_store(mcfg)
        exp = _client(mcfg).get_experiment_by_name(mcfg.logger.experiments.train)
        envelope = json.loads(exp.tags[VIEW_TAG_PREFIX + view_key("train")])
        assert isinstance(envelope["createdAt"], int) and envelope["name"]
        state = json.loads(envelope["state"])
        assert state["groupBy"]["groupByKeys"] == [{"mode": "tag", "groupByData": "cell"}]
        assert state["groupBy"]["aggregateFunction"] == "average"
        assert {"tags.`dataset`", "metrics.`test_acc`", "attributes.`Dataset`"} <= set(
            state["selectedColumns"]
        )
        bundle = _ui_bundle()
        assert f'"{VIEW_TAG_PREFIX}"' in bundle and '"viewStateShareKey"' in bundle
        for key in state:
            assert f'"{key}"' in bundle, key
        data = _client(mcfg).get_experiment_by_name(mcfg.logger.experiments.data)
        assert not any(k.startswith(VIEW_TAG_PREFIX) for k in data.tags)

    def test_old_store_is_upgraded_once(self, mcfg):
        """A store made before the UI tags gets them from init_store; a second call keeps
        the view as it is (its timestamp too).
        """
        from mlflow import MlflowClient

        Path(mcfg.paths.mlflow_dir).mkdir(parents=True)
        old = MlflowClient(mcfg.logger.tracking_uri).create_experiment(
            mcfg.logger.experiments.train, tags={"stage": "train"}
        )
        init_store(mcfg)
        tags = _client(mcfg).get_experiment(old).tags
        assert tags[KIND_TAG] == "custom_model_development"
        view = tags[VIEW_TAG_PREFIX + view_key("train")]
        init_store(mcfg)
        assert _client(mcfg).get_experiment(old).tags[VIEW_TAG_PREFIX + view_key("train")] == view

    def test_bad_view_field_is_named(self, mcfg):
        """A misspelt view field stops init_store with the field named."""
        with open_dict(mcfg):
            mcfg.logger.ui.views.train.metric = ["test_acc"]
        with pytest.raises(ValueError, match="logger.ui.views.*metric"):
            init_store(mcfg)


class TestRunOnThread:
    """mlflow_run makes every MLflow call on its own thread and records the run's
    end as a direct ``mlflow.start_run`` block does.
    """

    def test_finished_run_made_on_the_mlflow_thread(self, mcfg):
        import threading

        with mlflow_run(mcfg, "train", "ok", params={"a": 1}, tags={"k": "v"}) as mlflow:
            assert mlflow.call(lambda: threading.current_thread().name).startswith("giwt-mlflow")
            mlflow.log_metrics({"m": 0.5}, step=3)
            run_id = mlflow.active_run().info.run_id
        run = _client(mcfg).get_run(run_id)
        assert run.info.status == "FINISHED"
        assert run.data.params["a"] == "1" and run.data.tags["k"] == "v"
        assert [(m.step, m.value) for m in _client(mcfg).get_metric_history(run_id, "m")] == [
            (3, 0.5)
        ]

    def test_failed_run_is_marked_and_the_error_kept(self, mcfg):
        with pytest.raises(RuntimeError, match="boom"):
            with mlflow_run(mcfg, "train", "bad") as mlflow:
                run_id = mlflow.active_run().info.run_id
                raise RuntimeError("boom")
        assert _client(mcfg).get_run(run_id).info.status == "FAILED"
        with mlflow_run(mcfg, "train", "after") as mlflow:  # the next run starts cleanly
            assert mlflow.active_run().info.run_id != run_id

    def test_errors_of_a_call_reach_the_caller(self, mcfg):
        with mlflow_run(mcfg, "train", "err") as mlflow:
            with pytest.raises(Exception, match="(?i)param"):
                mlflow.log_params({"a": 1})
                mlflow.log_params({"a": 2})  # MLflow refuses to change a logged param


@pytest.fixture(scope="module")
def trained(tmp_path_factory, cfg_global):
    """Tiny ds4 data and three logged training runs: GIWT seeds 0 and 1, GIWT beta=none."""
    root = tmp_path_factory.mktemp("mlflow_ui")
    cfg = OmegaConf.create(OmegaConf.to_container(cfg_global, resolve=True))
    with open_dict(cfg):
        cfg.paths.data_dir = str(root / "data")
        cfg.paths.mlflow_dir = str(root / "mlflow")
        cfg.logger.tracking_uri = f"sqlite:///{root}/mlflow/mlflow.db"
        cfg.logger.enabled = True
        cfg.data.name, cfg.data.datasets = "ds4", ["ds4"]
        cfg.trainer.max_epochs = 1
    generate_scenes(cfg, "ds4", root / "scenes")
    shards = [root / f"s{k}.npz" for k in range(cfg.data.shards)]
    for k, p in enumerate(shards):
        generate_shard(cfg, "ds4", k, root / "scenes", p)
    merge_shards(cfg, "ds4", shards, dataset_dir(cfg, "ds4"))
    runs = {}
    for key, seed, beta in (("s0", 0, "paper"), ("s1", 1, "paper"), ("none", 0, "none")):
        run_cfg = OmegaConf.create(OmegaConf.to_container(cfg))
        with open_dict(run_cfg):
            run_cfg.seed, run_cfg.model.beta = seed, beta
        metrics, _ = train(run_cfg, root / "runs" / key)
        runs[key] = metrics
    return cfg, runs


class TestTrainingRun:
    """A training run's dataset inputs and grouping tags, read back from the store."""

    def _run(self, cfg, metrics):
        return _client(cfg).get_run(metrics["mlflow_run_id"])

    def test_splits_are_dataset_inputs(self, trained):
        """One input per split, context train/val/test, pointing at the split file, with the
        graph count of that file and a digest shared by runs on the same file.
        """
        cfg, runs = trained
        inputs = {}
        for key in ("s0", "s1"):
            run = self._run(cfg, runs[key])
            inputs[key] = {
                next(t.value for t in d.tags if t.key == "mlflow.data.context"): d.dataset
                for d in run.inputs.dataset_inputs
            }
        assert set(inputs["s0"]) == {"train", "val", "test"}
        assert len(self._run(cfg, runs["s0"]).inputs.dataset_inputs) == 3
        for split, ds in inputs["s0"].items():
            path = dataset_dir(cfg, "ds4") / f"{split}.npz"
            assert ds.name == f"ds4/r2.5/{split}"
            assert json.loads(ds.source)["uri"] == str(path.resolve())
            assert json.loads(ds.profile)["graphs"] == len(GraphStore.load(path))
            assert ds.digest == inputs["s1"][split].digest
        assert len({ds.digest for ds in inputs["s0"].values()}) == 3
        assert json.loads(inputs["s0"]["test"].profile)["graphs"] == runs["s0"]["test_graphs"]

    def test_digest_follows_content(self, trained, tmp_path):
        """A copy of a split has its digest; one graph less changes it; the maps are not
        what is read (the digest comes from the zip directory).
        """
        cfg, _ = trained
        src = dataset_dir(cfg, "ds4") / "train.npz"
        copy = tmp_path / "train.npz"
        shutil.copy(src, copy)
        assert split_dataset(copy, "x").digest == split_dataset(src, "x").digest
        store = GraphStore.load(src)
        store.select(np.arange(len(store) - 1)).save(copy)
        assert split_dataset(copy, "x").digest != split_dataset(src, "x").digest
        with zipfile.ZipFile(copy) as zf:
            assert all(i.CRC for i in zf.infolist() if i.file_size)

    def test_cell_groups_seeds_and_gives_the_mean(self, trained):
        """The two seeds share one cell, the beta=none variant has its own; the cell's runs
        in the store average to the mean of the seeds' test accuracies.
        """
        cfg, runs = trained
        tags = {k: self._run(cfg, m).data.tags for k, m in runs.items()}
        assert tags["s0"]["cell"] == tags["s1"]["cell"] != tags["none"]["cell"]
        cell = tags["s0"]["cell"]
        assert cell.startswith("ds4/giwt/") and cell.endswith("/r2.5")
        assert {"beta=paper", "pos_embedding=true"} <= set(tags["s0"]["variant"].split(","))
        assert "beta=none" in tags["none"]["variant"].split(",")
        assert (tags["s0"]["dataset"], tags["s0"]["model"], tags["s1"]["seed"]) == (
            "ds4",
            "giwt",
            "1",
        )
        exp = _client(cfg).get_experiment_by_name(cfg.logger.experiments.train)
        found = _client(cfg).search_runs([exp.experiment_id], f"tags.cell = '{cell}'")
        assert {r.info.run_id for r in found} == {runs[k]["mlflow_run_id"] for k in ("s0", "s1")}
        mean = statistics.fmean(r.data.metrics["test_acc"] for r in found)
        assert mean == pytest.approx(statistics.fmean(runs[k]["test_acc"] for k in ("s0", "s1")))

    def test_variant_keys(self):
        """Listed keys count where the config has them (the CNN and SAGE configs hold no
        GIWT keys); the radius is in the cell.
        """
        giwt_keys = {"self_term", "beta", "pos_embedding"}
        cfg = compose_cfg(["profile=tiny", "model=cnn", "data=ds2", "sensor.r_fov=1.5"])
        tags = cell_tags(cfg)
        assert tags["cell"] == f"ds2/cnn/{tags['variant']}/r1.5"
        sage = cell_tags(compose_cfg(["profile=tiny", "model=sage"]))
        for variant in (tags["variant"], sage["variant"]):
            assert variant == "default" or not giwt_keys & {
                p.split("=")[0] for p in variant.split(",")
            }
        with open_dict(cfg):
            cfg.logger.ui.variant_keys = ["model.beta", "data.extra"]
            cfg.data.extra = "x"
        assert cell_tags(cfg)["variant"] == "extra=x"
        with open_dict(cfg):
            del cfg.data.extra
        assert cell_tags(cfg)["variant"] == "default"


@pytest.mark.slow
def test_ui_opens_runs_view(trained, tmp_path):
    """Headless Chromium: the project's link opens the runs table of giwt-train grouped by
    cell, not the GenAI trace page.
    """
    if shutil.which("chromium") is None:
        skip_or_fail("chromium is not installed (Debian package chromium)", "GIWT_REQUIRE_CHROMIUM")
    cfg, _ = trained
    exp = _client(cfg).get_experiment_by_name(cfg.logger.experiments.train)
    db = cfg.logger.tracking_uri[len("sqlite:///") :]
    out = subprocess.run(
        [str(ROOT / "scripts" / "mlflow_ui_check.sh"), db, str(tmp_path), exp.experiment_id],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    page = (tmp_path / "project.html").read_text()
    assert "Send your first trace" not in page
    assert "ds4/giwt/" in page and "test_acc" in page
    assert (tmp_path / "project.png").stat().st_size > 10_000


def test_launcher_links(tmp_path, capsys):
    """`python -m giwt.tracking_ui --links` prints, per experiment, the link to its runs table
    in the model-training view (the train one with its saved view); the server binds locally.
    """
    from giwt.tracking_ui import main, server_command

    over = ["profile=tiny", f"paths.root_dir={tmp_path}"]
    assert main(["--links", *over]) == 0
    lines = dict(line.split() for line in capsys.readouterr().out.splitlines())
    cfg = compose_cfg(over)
    exp = _client(cfg).get_experiment_by_name("giwt-train")
    assert lines["giwt-train"] == (
        f"http://127.0.0.1:5000/#/experiments/{exp.experiment_id}/runs"
        "?workflowType=machine_learning&viewStateShareKey=giwt-train"
    )
    assert set(lines) == set(cfg.logger.experiments.values())
    cmd = server_command(cfg)
    assert cmd[cmd.index("--host") + 1] == "127.0.0.1"
    assert main(["--links", "profile=nope"]) == 2
