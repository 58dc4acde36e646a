"""The fusion baselines: GraphSAGE and GAT given GIWT's neighbour position, the early-fusion
CNN, their table beside Table I's CNN, its verdict, and their place in the workflow."""

from __future__ import annotations

import pandas as pd
import pytest
from conftest import job_counts

from giwt.config import ConfigError, compose_cfg
from giwt.models import build_model
from giwt.registry import model_labels
from giwt.report.fusion_summary import VERDICTS, baselines_verdict
from giwt.report.tables import table1, table1_paired


class TestConfig:
    @pytest.mark.parametrize("name, base", [("sage_pos", "sage"), ("gat_pos", "gat")])
    def test_position_variants(self, name, base):
        """Each variant is its published model with the cell embedding, and a Table I row."""
        cfg = compose_cfg([f"model={name}"]).model
        published = compose_cfg([f"model={base}"]).model
        assert cfg.position_input == "embedding" and published.position_input == "none"
        assert {k: v for k, v in cfg.items() if k not in ("name", "position_input")} == {
            k: v for k, v in published.items() if k not in ("name", "position_input")
        }
        assert name in model_labels()
        with_pos = sum(p.numel() for p in build_model(name).parameters())
        without = sum(p.numel() for p in build_model(base).parameters())
        assert with_pos > without  # the embedding's parameters

    @pytest.mark.parametrize(
        "override, field",
        [
            ("fusion.baselines.models=[cnn,sage_pos]", "fusion.baselines.models"),
            ("fusion.baselines.models=[sage_pos,sage_pos]", "fusion.baselines.models"),
            ("fusion.baselines.models=[nosuch]", "fusion.baselines.models"),
            ("fusion.baselines.datasets=[ds9]", "fusion.baselines.datasets"),
            ("fusion.baselines.datasets=[]", "fusion.baselines.datasets"),
        ],
    )
    def test_bad_values_named(self, override, field):
        with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
            compose_cfg([override])


class TestTable:
    """The baselines' table is Table I's, over the runs it is given, under its own label."""

    def test_accuracy_and_paired_difference(self, fake_training_run):
        cnn = fake_training_run("cnn", "ds4", 0, [1, 0, 1, 0, 1, 0, 1, 0])
        fused = fake_training_run("cnn_fused", "ds4", 0, [1, 1, 1, 0, 1, 1, 1, 0])
        gat = fake_training_run("gat_pos", "ds4", 0, [1, 0, 1, 0, 0, 0, 1, 0])
        files = [cnn, fused, gat]
        frame, tex = table1(files, n_boot=50, label="table:fusion_baselines", title="T. ")
        acc = frame.set_index("model").test_acc_mean
        assert acc.to_dict() == pytest.approx({"cnn": 0.5, "cnn_fused": 0.75, "gat_pos": 0.375})
        assert r"\label{table:fusion_baselines}" in tex and "T. Test accuracy" in tex
        paired, ptex = table1_paired(files, n_boot=50, label="table:fusion_baselines_paired")
        diff = paired.set_index("model").diff_mean
        assert diff.to_dict() == pytest.approx({"cnn_fused": 0.25, "gat_pos": -0.125})
        assert r"\label{table:fusion_baselines_paired}" in ptex

    def test_default_labels_unchanged(self, fake_training_run):
        files = [fake_training_run(m, "ds1", 0, [1, 0]) for m in ("cnn", "sage")]
        assert r"\label{table:expert_data_performance}" in table1(files, n_boot=10)[1]
        assert r"\label{table:paired_vs_cnn}" in table1_paired(files, n_boot=10)[1]


def test_verdict_counts_and_bounds():
    """Better, worse and neither counted per model; the range and the top upper bound."""
    frame = pd.DataFrame(
        {
            "model": ["cnn_fused", "cnn_fused", "sage_pos"],
            "baseline": "cnn",
            "dataset": ["ds1", "ds4", "ds4"],
            "diff_mean": [0.02, -0.05, 0.0],
            "ci_lo": [0.01, -0.08, -0.03],
            "ci_hi": [0.04, -0.02, 0.03],
        }
    )
    text = baselines_verdict(frame)
    assert VERDICTS["table1_fusion_paired"] is baselines_verdict
    assert (
        "CNN (early fusion): better on 1, worse on 1, indistinguishable on 0 of 2 datasets "
        "(differences -0.050 to +0.020; no interval reaches above +0.040)" in text
    )
    assert "GraphSAGE (+ position): better on 0, worse on 0, indistinguishable on 1 of 1" in text


class TestWorkflow:
    def test_fusion_trains_them_and_all_does_not(self, tiny_dry_run):
        """`fusion` trains each baseline on its datasets into Table I's run tree and builds
        the table once; the neighbour ablation reads their checkpoints; `all` trains none."""
        cfg = compose_cfg(["profile=tiny"])
        bl = cfg.fusion.baselines
        out = tiny_dry_run("fusion")
        assert job_counts(out)["table1_fusion"] == 1
        commands = [line for line in out.stdout.splitlines() if "giwt.train.seeds" in line]
        for m in bl.models:
            for d in bl.datasets:
                (command,) = [c for c in commands if f"model={m} " in c and f"data={d} " in c]
                assert f"results/runs/train/{d}/{m} " in command, command
        ablation = out.stdout.split("rule neighbour_ablation:")[1].split("\n\n")[0]
        for m in bl.models:
            assert f"results/runs/train/{bl.datasets[0]}/{m}/seed0/checkpoint.pt" in ablation
        every = tiny_dry_run("all").stdout
        assert "table1_fusion" not in every
        assert not any(f"model={m} " in every for m in bl.models)
