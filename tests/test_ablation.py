"""The GIWT ablation, the variant chosen on validation accuracy, and ``model=giwt_best``
(docs/design.md#giwt-self-term): the grid, the choice, the choice file and its bad input.
"""

from __future__ import annotations

import json
import os
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from giwt.config import ConfigError, compose_cfg, config_digest, declared_reads, validate_cfg
from giwt.model_options import VARIANT_KEYS, read_variant, resolve_variant
from giwt.report.ablation import (
    ablation_cells,
    cell_name,
    cell_overrides,
    choose_variant,
    experiment_grid,
    write_ablation,
    write_ablation_choice,
)
from giwt.train.predictions import FILE_NAME, write_predictions
from giwt.utils import write_json


class TestGrid:
    def test_full_grid_is_the_experiments_sweep(self):
        """With no profile cut, the cells are the 3 x 5 x 2 sweep of +experiment=giwt_ablation,
        the literal equations first.
        """
        grid = experiment_grid()
        assert grid == {
            "self_term": ["paper", "skip", "root"],
            "beta": ["paper", "learned", "taylor", "geometric", "none"],
            "pos_embedding": [True, False],
        }
        cells = ablation_cells(compose_cfg(["profile=paper"]))
        assert len(cells) == 30 and next(iter(cells)) == "paper-paper-pos"

    def test_profile_cut(self):
        """Quick and study cut the grid to self_term x {paper, learned} with the embedding on."""
        cells = ablation_cells(compose_cfg(["profile=study"]))
        assert cells == ablation_cells(compose_cfg(["profile=quick"]))
        assert list(cells) == [
            "paper-paper-pos",
            "paper-learned-pos",
            "skip-paper-pos",
            "skip-learned-pos",
            "root-paper-pos",
            "root-learned-pos",
        ]

    def test_cell_overrides(self):
        cfg = compose_cfg(["profile=paper"])
        assert cell_overrides(cfg, "skip-none-nopos") == [
            "model=giwt",
            "model.self_term=skip",
            "model.beta=none",
            "model.pos_embedding=false",
        ]
        with pytest.raises(ConfigError, match="unknown ablation cell 'skip-x-pos'"):
            cell_overrides(cfg, "skip-x-pos")

    @pytest.mark.parametrize(
        "override,field",
        [
            (
                "report.ablation.grid={self_term:[paper,sideways],beta:[paper],pos_embedding:[true]}",
                "report.ablation.grid.self_term",
            ),
            ("report.ablation.grid={self_term:[paper],beta:[paper]}", "report.ablation.grid"),
            (
                "report.ablation.grid={self_term:[],beta:[paper],pos_embedding:[true]}",
                "report.ablation.grid.self_term",
            ),
            ("report.ablation.data=ds9", "report.ablation.data"),
            ("report.ablation.seeds=[]", "report.ablation.seeds"),
        ],
    )
    def test_bad_grid_is_named_at_config_time(self, override, field):
        with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
            validate_cfg(compose_cfg(["profile=paper", override]))  # paper: the full grid


def _run(root, cell, seed, val_acc, correct):
    """One ablation run's metrics.json and test predictions (1 = right, all labels right)."""
    variant = dict(zip(VARIANT_KEYS, cell, strict=True))
    run = root / cell_name(variant) / f"seed{seed}"
    run.mkdir(parents=True)
    n = len(correct)
    write_predictions(
        run / FILE_NAME,
        {
            "index": np.arange(n),
            "label": np.ones(n),
            "predicted": np.where(correct, 1, 0),
            "correct": np.asarray(correct, dtype=np.uint8),
            "scene_seed": np.arange(n) // 5,
        },
    )
    (run / "metrics.json").write_text(
        json.dumps(
            {
                "dataset": "ds4",
                "model": "giwt",
                "seed": seed,
                "val_acc": val_acc,
                "test_acc": float(np.mean(correct)),
                "variant": variant,
            }
        )
    )
    return run / "metrics.json"


class TestChoice:
    def test_choice_reads_validation_only(self, tmp_path):
        """The cell with the higher mean validation accuracy is chosen even though the other
        one is better on the test split; the table shows both and marks the choice.
        """
        cfg = compose_cfg(["profile=tiny"])  # grid: paper and root, beta learned, pos on
        rng = np.random.default_rng(0)
        files = [
            _run(tmp_path, ("paper", "learned", True), s, 0.70 + 0.01 * s, rng.random(50) < 0.9)
            for s in (0, 1)
        ]
        files += [
            _run(tmp_path, ("root", "learned", True), s, 0.80, rng.random(50) < 0.6) for s in (0, 1)
        ]
        out = SimpleNamespace(
            tex=tmp_path / "t.tex", csv=tmp_path / "t.csv", choice=tmp_path / "best.json"
        )
        result = write_ablation(cfg, files, out)
        assert not out.choice.exists()  # the table's rule writes no choice
        assert write_ablation_choice(cfg, files, out.choice) == result["choice"]
        choice = json.loads(out.choice.read_text())
        assert choice["variant"] == {"self_term": "root", "beta": "learned", "pos_embedding": True}
        assert choice["cell"] == "root-learned-pos" and choice["seeds"] == [0, 1]
        assert choice["val_acc"] == pytest.approx(0.80)
        frame = pd.read_csv(out.csv)
        assert list(frame.cell) == ["paper-learned-pos", "root-learned-pos"]
        assert list(frame.chosen) == [False, True]
        assert frame.test_acc[0] > frame.test_acc[1]  # the test split did not choose
        assert frame.val_acc[0] == pytest.approx(0.705)
        assert "\\textbf{0.800}" in out.tex.read_text()
        assert read_variant(out.choice) == choice["variant"]
        assert result["choice"] == choice

    def test_choice_file_is_rewritten_only_when_the_choice_changes(self, tmp_path):
        """A rerun with the same choice (another bootstrap size) leaves the choice file as
        it was, bytes, inode and mtime; a changed choice replaces it with write_json's bytes.
        """
        cfg = compose_cfg(["profile=tiny"])
        paper, root = ("paper", "learned", True), ("root", "learned", True)
        files = [_run(tmp_path / "a", paper, s, 0.7, np.ones(20, bool)) for s in (0, 1)]
        files += [_run(tmp_path / "a", root, s, 0.8, np.ones(20, bool)) for s in (0, 1)]
        out = SimpleNamespace(
            tex=tmp_path / "t.tex", csv=tmp_path / "t.csv", choice=tmp_path / "best.json"
        )
        first = write_ablation_choice(cfg, files, out.choice)
        write_json(tmp_path / "plain.json", first)
        assert out.choice.read_bytes() == (tmp_path / "plain.json").read_bytes()
        old = 1_000_000_000_000_000_000  # an mtime no rewrite could keep
        os.utime(out.choice, ns=(old, old))
        before = out.choice.stat()
        cfg.report.bootstrap = int(cfg.report.bootstrap) + 1
        assert write_ablation_choice(cfg, files, out.choice) == first
        after = out.choice.stat()
        assert (after.st_mtime_ns, after.st_ino) == (before.st_mtime_ns, before.st_ino)
        assert out.choice.read_bytes() == (tmp_path / "plain.json").read_bytes()

        files = [_run(tmp_path / "b", paper, s, 0.9, np.ones(20, bool)) for s in (0, 1)]
        files += [_run(tmp_path / "b", root, s, 0.8, np.ones(20, bool)) for s in (0, 1)]
        changed = write_ablation_choice(cfg, files, out.choice)
        assert changed["cell"] == "paper-learned-pos" != first["cell"]
        assert out.choice.stat().st_mtime_ns != old
        assert json.loads(out.choice.read_text()) == changed
        assert not list(tmp_path.glob(".best.json.*"))  # the temporary file was renamed

    def test_tie_goes_to_the_earlier_cell(self):
        frame = pd.DataFrame({"cell": ["a", "b", "c"], "val_acc": [0.7, 0.8, 0.8]})
        assert choose_variant(frame).cell == "b"

    def test_missing_cell_is_named(self, tmp_path):
        cfg = compose_cfg(["profile=tiny"])
        files = [_run(tmp_path, ("paper", "learned", True), 0, 0.7, np.ones(10, bool))]
        out = SimpleNamespace(
            tex=tmp_path / "t.tex", csv=tmp_path / "t.csv", choice=tmp_path / "best.json"
        )
        for write in (
            lambda: write_ablation(cfg, files, out),
            lambda: write_ablation_choice(cfg, files, out.choice),
        ):
            with pytest.raises(ValueError, match="no runs of cells \\['root-learned-pos'\\]"):
                write()
        assert not out.choice.exists()

    def test_choice_digest_ignores_how_the_table_reports(self):
        """The choice's rule reads neither the bootstrap nor the seed: editing them leaves
        its rerun digest, so the choice and the trainings that read it, as they were.
        """
        entry = "giwt.report.ablation:write_ablation_choice"
        keys = declared_reads(entry)
        assert "report.bootstrap" not in keys and "seed" not in keys
        cfg = compose_cfg(["profile=tiny"])
        other = compose_cfg(["profile=tiny", "report.bootstrap=201", "seed=7"])
        assert config_digest(cfg, keys) == config_digest(other, keys)
        grid = compose_cfg(["profile=tiny", "report.ablation.seeds=[0,1]"])
        assert config_digest(cfg, keys) != config_digest(grid, keys)


class TestVariantFile:
    def test_giwt_best_builds_the_chosen_variant(self, tmp_path):
        """model=giwt_best with a choice file builds GIWT with those options, and the
        resolved config (what the checkpoint keeps) names no file.
        """
        from giwt.models import build_model_from_cfg

        path = tmp_path / "best.json"
        path.write_text(
            json.dumps(
                {"variant": {"self_term": "root", "beta": "learned", "pos_embedding": False}}
            )
        )
        cfg = compose_cfg(
            ["model=giwt_best", f"model.variant_file={path}", "model.encoder_channels=[4,8,8]"]
        )
        resolved = resolve_variant(dict(cfg.model))
        assert "variant_file" not in resolved
        assert (resolved["self_term"], resolved["beta"], resolved["pos_embedding"]) == (
            "root",
            "learned",
            False,
        )
        net = build_model_from_cfg(cfg.model)
        root = compose_cfg(
            [
                "model=giwt",
                "model.self_term=root",
                "model.beta=learned",
                "model.pos_embedding=false",
                "model.encoder_channels=[4,8,8]",
            ]
        )
        same = build_model_from_cfg(root.model)
        assert [(k, v.shape) for k, v in net.state_dict().items()] == [
            (k, v.shape) for k, v in same.state_dict().items()
        ]

    @pytest.mark.parametrize(
        "text,words",
        [
            (None, "does not exist"),
            ("{not json", "not a JSON choice file"),
            ('{"variant": {"self_term": "root"}}', "exactly the keys"),
            (
                '{"variant": {"self_term": "sideways", "beta": "paper", "pos_embedding": true}}',
                "model.self_term='sideways'",
            ),
        ],
    )
    def test_bad_choice_file_is_named(self, tmp_path, text, words):
        path = tmp_path / "best.json"
        if text is not None:
            path.write_text(text)
        with pytest.raises(ConfigError, match="model.variant_file") as err:
            read_variant(path)
        assert words in str(err.value) and str(path) in str(err.value)


class TestPolicies:
    def test_planner_and_dagger_policies_hold_their_base_model(self):
        """Every model has a planner-key-point and a DAgger policy that loads its checkpoint;
        Table I's rows are the snapshot models only.
        """
        from giwt.registry import model_labels, model_names, policy, snapshot_models

        for model in snapshot_models():
            for source in ("planner", "dagger"):
                p = policy(f"{model}_{source}")
                assert (p.model, p.source, p.kind) == (model, source, "model")
        assert list(model_labels()) == list(snapshot_models())
        assert sorted(snapshot_models()) == model_names()

    def test_dagger_policy_needs_a_round(self):
        with pytest.raises(ConfigError, match="data.dagger_rounds=0"):
            validate_cfg(compose_cfg(["data.dagger_rounds=0"]))


def test_short_last_batch_is_merged():
    """Training batches cover every graph once; a last batch under half the batch size
    joins the one before; evaluation batches are left as they are.
    """
    from giwt.train.loop import batch_bounds

    for n in (1, 10, 63, 64, 65, 95, 96, 97, 128, 150):
        bounds = batch_bounds(n, 64, merge_short=True)
        assert bounds[0][0] == 0 and bounds[-1][1] == n
        assert all(a[1] == b[0] for a, b in zip(bounds, bounds[1:], strict=False))
        sizes = [b - a for a, b in bounds]
        assert len(sizes) == 1 or min(sizes) >= 32, (n, sizes)
    assert batch_bounds(150, 64) == [(0, 64), (64, 128), (128, 150)]
    assert batch_bounds(150, 64, merge_short=True) == [(0, 64), (64, 150)]
