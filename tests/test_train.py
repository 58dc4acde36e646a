"""Train stage: the loop, checkpoints, the Hydra CLI (single run and multirun) and MLflow."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import torch
from omegaconf import OmegaConf, open_dict

from giwt.data.dataset import DatasetMismatchError, dataset_dir
from giwt.data.generate import generate_scenes, generate_shard, merge_shards
from giwt.train import CheckpointError, load_checkpoint, train
from giwt.train.predictions import read_predictions


@pytest.fixture(scope="module")
def tiny_root(tmp_path_factory, cfg_global):
    """A root with the tiny ds4 dataset built once for this module."""
    root = tmp_path_factory.mktemp("root")
    cfg = OmegaConf.create(OmegaConf.to_container(cfg_global, resolve=True))
    with open_dict(cfg):
        cfg.paths.data_dir = str(root / "data")
    generate_scenes(cfg, "ds4", root / "scenes")
    shards = [root / f"s{k}.npz" for k in range(cfg.data.shards)]
    for k, p in enumerate(shards):
        generate_shard(cfg, "ds4", k, root / "scenes", p)
    merge_shards(cfg, "ds4", shards, dataset_dir(cfg, "ds4"))
    return root


@pytest.fixture
def tcfg(cfg, tiny_root):
    """The tiny config reading the module's dataset, trained on ds4."""
    with open_dict(cfg):
        cfg.paths.data_dir = str(tiny_root / "data")
        cfg.data.name, cfg.data.datasets = "ds4", ["ds4"]
    return cfg


class TestTrainLoop:
    """Seeded, repeatable training with checkpoints that carry their config."""

    def test_repeatable(self, tcfg, tmp_path):
        """Two runs with one seed give identical metrics and weights."""
        m1, o1 = train(tcfg, tmp_path / "a")
        m2, o2 = train(tcfg, tmp_path / "b")
        for key in ("test_acc", "val_acc", "best_epoch"):
            assert m1[key] == m2[key]
        assert [h["train_loss"] for h in m1["history"]] == [h["train_loss"] for h in m2["history"]]
        for (k, a), (_, b) in zip(
            o1["model"].state_dict().items(), o2["model"].state_dict().items(), strict=True
        ):
            assert torch.equal(a, b), k
        saved = json.loads((tmp_path / "a" / "metrics.json").read_text())
        assert saved["test_acc"] == m1["test_acc"] and 0.0 <= saved["test_acc"] <= 1.0
        assert (tmp_path / "a" / "confusion.png").stat().st_size > 0
        preds = read_predictions(tmp_path / "a" / "test_predictions.npz")
        assert len(preds["correct"]) == saved["test_graphs"]
        assert preds["correct"].mean() == pytest.approx(saved["test_acc"])

    def test_seeds_in_one_process_equal_separate_runs(self, tcfg, tmp_path):
        """train_seeds writes one run a seed under the cell's root, and each seed's run is
        the run a process of its own gives (the same metrics and weights).
        """
        from giwt.train.loop import train_seeds

        with open_dict(tcfg):
            tcfg.trainer.seeds = [0, 1]
        runs = train_seeds(tcfg, tmp_path / "cell")
        assert [m["seed"] for m in runs] == [0, 1]
        with open_dict(tcfg):
            tcfg.seed = 1
        alone, objects = train(tcfg, tmp_path / "alone")
        for key in ("test_acc", "val_acc", "best_epoch", "history", "confusion"):
            assert runs[1][key] == alone[key], key
        saved, _ = load_checkpoint(tmp_path / "cell" / "seed1" / "checkpoint.pt")
        for k, v in objects["model"].state_dict().items():
            assert torch.equal(saved.state_dict()[k], v), k
        assert json.loads((tmp_path / "cell" / "seed0" / "metrics.json").read_text())["seed"] == 0

    def test_checkpoint_roundtrip_and_mismatch(self, tcfg, tmp_path):
        """A checkpoint reloads to the same outputs; a mismatched config names both."""
        _, objects = train(tcfg, tmp_path / "run")
        ckpt = tmp_path / "run" / "checkpoint.pt"
        model, mcfg = load_checkpoint(ckpt, expected_model="giwt")
        assert mcfg["name"] == "giwt"
        ref = objects["model"].eval()
        from giwt.data.dataset import load_split

        batch = load_split(tcfg, "test").store.batch(list(range(3)))
        assert torch.allclose(model(batch), ref(batch), atol=1e-6)
        with pytest.raises(CheckpointError, match="'giwt'.*'cnn'"):
            load_checkpoint(ckpt, expected_model="cnn")
        other = dict(mcfg, encoder_channels=[8, 16, 32])
        with pytest.raises(CheckpointError, match="encoder_channels.*checkpoint config.*requested"):
            load_checkpoint(ckpt, model_cfg=other)
        (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
        with pytest.raises(CheckpointError, match="junk.pt"):
            load_checkpoint(tmp_path / "junk.pt")

    def test_test_split_not_resident_while_training(self, tcfg, tmp_path, monkeypatch):
        """The test split is checked at start-up, released, and read again for the test
        pass: no training step runs with its maps alive (the training memory bound). The heap
        is tuned only after the start-up reads.
        """
        import gc
        import weakref

        from giwt.train import loop

        loaded, alive_in_training = [], []
        real_load, real_epoch = loop.load_split, loop.train_epoch

        def load(cfg, split, expected=None):
            ds = real_load(cfg, split, expected)
            loaded.append((split, weakref.ref(ds.store.maps)))
            return ds

        def epoch(*args, **kwargs):
            gc.collect()
            alive_in_training.append([s for s, ref in loaded if ref() is not None])
            return real_epoch(*args, **kwargs)

        monkeypatch.setattr(loop, "load_split", load)
        monkeypatch.setattr(loop, "train_epoch", epoch)
        monkeypatch.setattr(
            loop,
            "tune_cpu_allocator",  # the data keep mappings of their own
            lambda: loaded.append(("tune", lambda: None)),
        )
        metrics, _ = train(tcfg, tmp_path / "run")
        assert [s for s, _ in loaded] == ["train", "val", "test", "tune", "test"]
        assert alive_in_training and all(a == ["train", "val"] for a in alive_in_training)
        assert metrics["test_graphs"] == len(real_load(tcfg, "test"))

    def test_test_split_changed_during_training_is_refused(self, tcfg, tmp_path, monkeypatch):
        """A test file replaced between the start-up check and the test pass names the file."""
        import os
        import shutil

        from giwt.train import loop

        data = tmp_path / "data"
        shutil.copytree(tcfg.paths.data_dir, data)
        with open_dict(tcfg):
            tcfg.paths.data_dir = str(data)
        test_file = dataset_dir(tcfg, "ds4") / "test.npz"
        real_epoch = loop.train_epoch

        def epoch(*args, **kwargs):  # rewritten with the same bytes: only its stamp moves
            test_file.write_bytes(test_file.read_bytes())
            os.utime(test_file, ns=(1, 1))
            return real_epoch(*args, **kwargs)

        monkeypatch.setattr(loop, "train_epoch", epoch)
        with pytest.raises(DatasetMismatchError, match=r"test\.npz: the test split changed"):
            train(tcfg, tmp_path / "run")
        assert not (tmp_path / "run" / "metrics.json").exists()


class TestBadInput:
    """Clear errors before any training."""

    def test_missing_split(self, cfg, tmp_path):
        """A dataset that was never built names the missing file."""
        with open_dict(cfg):
            cfg.data.name, cfg.data.datasets = "ds2", ["ds2"]
        with pytest.raises(DatasetMismatchError, match="ds2.*train.npz"):
            train(cfg, tmp_path / "x")
        assert not (tmp_path / "x").exists()

    def test_other_radius(self, tcfg, tmp_path):
        """Data built at r_fov 2.5 are refused by a model configured for 2.0."""
        with open_dict(tcfg):
            tcfg.model.r_fov = 2.0
        with pytest.raises(DatasetMismatchError, match="r_fov=2.5.*r_fov=2.0"):
            train(tcfg, tmp_path / "x")

    def test_unknown_model_cli(self, tiny_root, repo_env):
        """Python -m giwt.train model=foo fails with a message naming the option."""
        out = subprocess.run(
            [sys.executable, "-m", "giwt.train", "model=foo"],
            cwd=tiny_root,
            env=repo_env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert out.returncode != 0 and "foo" in out.stderr
        assert "Traceback" not in out.stderr


def test_seeds_cli_refuses_repeated_seeds(tiny_root, repo_env):
    """Python -m giwt.train.seeds with a seed given twice fails before training, naming the
    field and its value.
    """
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "giwt.train.seeds",
            "profile=tiny",
            "data=ds4",
            "trainer.seeds=[0,0]",
            "logger.enabled=false",
        ],
        cwd=tiny_root,
        env=repo_env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    text = out.stdout + out.stderr
    assert out.returncode == 2, text[-3000:]
    assert "trainer.seeds" in text and "[0, 0]" in text and "Traceback" not in text
    assert not list(tiny_root.rglob("seed0/metrics.json"))


class TestHydraCLI:
    """The Hydra app as users type it; runs land in the MLflow store. One single run in the
    developer loop; the multiruns (several trainings each) are ``slow``.
    """

    def _run(self, args, root, env):
        env = dict(env, GIWT_ROOT=str(root))
        flags = [a for a in args if a == "-m"]
        rest = [a for a in args if a != "-m"]
        return subprocess.run(
            [
                sys.executable,
                "-m",
                "giwt.train",
                *flags,
                "profile=tiny",
                "data=ds4",
                "trainer.device=cpu",
                *rest,
            ],
            cwd=root,
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
        )

    def test_single_run_logs_mlflow(self, tiny_root, repo_env):
        """A tiny train writes its run directory and an MLflow run with test_acc."""
        out = self._run(["model=cnn", "seed=3"], tiny_root, repo_env)
        assert out.returncode == 0, out.stderr[-3000:]
        run_dir = tiny_root / "results" / "runs" / "train" / "ds4" / "cnn" / "seed3"
        assert (run_dir / "checkpoint.pt").exists() and (run_dir / "metrics.json").exists()
        from mlflow import MlflowClient

        client = MlflowClient(f"sqlite:///{tiny_root}/results/mlflow/mlflow.db")
        exp = client.get_experiment_by_name("giwt-train")
        runs = client.search_runs([exp.experiment_id], "tags.model = 'cnn' and tags.seed = '3'")
        assert len(runs) == 1
        run = runs[0]
        assert "test_acc" in run.data.metrics and run.data.tags["dataset"] == "ds4"
        assert run.data.params["model.name"] == "cnn"
        assert {a.path for a in client.list_artifacts(run.info.run_id)} >= {
            "checkpoint.pt",
            "confusion.png",
            "config.yaml",
        }
        history = client.get_metric_history(run.info.run_id, "val_acc")
        assert len(history) == json.loads((run_dir / "metrics.json").read_text())["epochs"]

    @pytest.mark.slow
    def test_multirun_ablation(self, tiny_root, repo_env, tmp_path):
        """The documented ablation multirun runs every variant, grouped by one tag (in its
        own sweep directory, so no other test's runs are counted).
        """
        sweep = tmp_path / "sweep"
        out = self._run(
            [
                "-m",
                "+experiment=giwt_ablation",
                "model.self_term=paper,root",
                "model.beta=paper,learned",
                "model.pos_embedding=true",
                "logger.enabled=false",
                f"hydra.sweep.dir={sweep}",
            ],
            tiny_root,
            repo_env,
        )
        assert out.returncode == 0, out.stderr[-3000:]
        metrics = list(sweep.rglob("metrics.json"))
        assert len(metrics) == 4

    @pytest.mark.slow
    def test_multirun_encoder_width(self, tiny_root, repo_env, tmp_path):
        """The documented encoder-width multirun trains one run per width."""
        sweep = tmp_path / "sweep"
        out = self._run(
            [
                "-m",
                "+experiment=encoder_width",
                "model=cnn",
                "model.encoder_channels=[4,4,4],[4,8,8]",
                "logger.enabled=false",
                f"hydra.sweep.dir={sweep}",
            ],
            tiny_root,
            repo_env,
        )
        assert out.returncode == 0, out.stderr[-3000:]
        runs = [
            d
            for d in sweep.iterdir()
            if "experiment=encoder_width" in d.name and (d / "metrics.json").exists()
        ]
        assert len(runs) == 2, runs

    @pytest.mark.slow
    def test_multirun_models(self, tiny_root, repo_env):
        """`-m model=cnn,giwt seed=0,1` trains four runs sharing the sweep's group tag."""
        out = self._run(["-m", "model=cnn,giwt", "seed=0,1"], tiny_root, repo_env)
        assert out.returncode == 0, out.stderr[-3000:]
        from mlflow import MlflowClient

        client = MlflowClient(f"sqlite:///{tiny_root}/results/mlflow/mlflow.db")
        exp = client.get_experiment_by_name("giwt-train")
        runs = client.search_runs([exp.experiment_id], "tags.group LIKE 'multirun:%'")
        assert len(runs) == 4 and len({r.data.tags["group"] for r in runs}) == 1


def test_cli_empty_split_is_clear(tiny_root, repo_env, tmp_path):
    """An empty split stops the CLI with the file named and no traceback."""
    from giwt.data.store import GraphStore

    root = tmp_path / "r"
    split_dir = root / "data" / "datasets" / "ds5" / "r2.5"
    for name in ("train", "val", "test"):
        GraphStore(
            attrs={"r_fov": 2.5, "map_size": 101, "resolution": 0.05, "beams": 360}
        ).finalize().save(split_dir / f"{name}.npz")
    env = dict(repo_env, GIWT_ROOT=str(root))
    out = subprocess.run(
        [sys.executable, "-m", "giwt.train", "profile=tiny", "data=ds5", "logger.enabled=false"],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 2
    assert "empty" in out.stderr + out.stdout and "Traceback" not in out.stderr
