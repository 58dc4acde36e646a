"""Report stage: tables from saved metrics, and rollout metrics on hand-built episodes."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from giwt.report.split_stats import SPLIT_COLUMNS
from giwt.report.tables import (
    best_mask,
    format_mean_std,
    table1,
    table1_paired,
    table2,
    table3,
)
from giwt.sim.evaluate import add_flowtime, eval_map_type, eval_scene_seed, policy_metrics


def _episode(policy, scene, reached, length, decisions=(), task="I"):
    return {
        "task": task,
        "policy": policy,
        "scene": scene,
        "map_type": "A",
        "seed": scene,
        "observed": 0,
        "reached": reached,
        "unreachable": False,
        "path_length": length,
        "time": length * 2,
        "collisions": 0,
        "sim_time": 10.0,
        "decisions": [{"choice": c, "expert": e} for c, e in decisions],
        "moving_reached": [reached, True],
        "moving_lengths": [length, 10.0],
    }


class TestTable1:
    """Table I: mean over seeds with a seed x graph bootstrap interval, the best bolded;
    the paired table gives each model minus CNN on the same seeds and graphs.
    """

    @staticmethod
    def outcomes(acc: float, n: int = 200) -> np.ndarray:
        """N test graphs of which round(acc n) are right, spread over the split."""
        k = int(round(acc * n))
        out = np.zeros(n, dtype=np.uint8)
        out[np.linspace(0, n - 1, k).round().astype(int)] = 1
        return out

    @pytest.fixture
    def files(self, fake_training_run):
        values = {
            ("cnn", "ds1"): [0.70, 0.72],
            ("giwt", "ds1"): [0.80, 0.84],
            ("cnn", "ds4"): [0.90, 0.90],
            ("giwt", "ds4"): [0.85, 0.87],
        }
        return [
            fake_training_run(model, ds, seed, self.outcomes(acc))
            for (model, ds), accs in values.items()
            for seed, acc in enumerate(accs)
        ]

    def test_values_and_bold(self, files):
        frame, tex = table1(files, profile="tiny", n_boot=500, seed=0)
        row = frame[(frame.model == "giwt") & (frame.dataset == "ds1")].iloc[0]
        assert row.test_acc_mean == pytest.approx(0.82)
        assert row.test_acc_std == pytest.approx(np.std([0.80, 0.84], ddof=1))
        assert row.ci_lo < 0.82 < row.ci_hi and row.seeds == 2 and row.test_graphs == 200
        # 200 graphs: the test-sampling half-width alone is about 1.96 sqrt(p q / n) = 0.053
        assert 0.03 < row.half_width < 0.09
        assert "\\toprule" in tex and "\\bottomrule" in tex
        assert "\\textbf{0.820 {\\scriptsize [" in tex  # GIWT best on dataset 1
        assert "\\textbf{0.900 {\\scriptsize [" in tex  # CNN best on dataset 4
        assert "profile tiny, 2 seeds" in tex

    def test_identical_runs_have_a_point_interval(self, fake_training_run):
        """Every graph right in every seed: nothing to resample, the interval is [1, 1]."""
        files = [fake_training_run("cnn", "ds1", s, np.ones(50)) for s in range(3)]
        row = table1(files, n_boot=200)[0].iloc[0]
        assert row.ci_lo == row.ci_hi == row.test_acc_mean == 1.0

    def test_paired_against_cnn(self, files):
        frame, tex = table1_paired(files, profile="tiny", n_boot=500, seed=0)
        ds1 = frame[frame.dataset == "ds1"].iloc[0]
        assert ds1.model == "giwt" and ds1.diff_mean == pytest.approx(0.82 - 0.71)
        assert ds1.ci_lo < ds1.diff_mean < ds1.ci_hi and ds1.excludes_zero
        ds4 = frame[frame.dataset == "ds4"].iloc[0]
        assert ds4.diff_mean == pytest.approx(0.86 - 0.90)
        assert "+0.110" in tex and "table:paired_vs_cnn" in tex

    def test_missing_predictions_are_named(self, tmp_path):
        f = tmp_path / "metrics.json"
        f.write_text(json.dumps({"dataset": "ds1", "model": "cnn", "seed": 0, "test_acc": 1}))
        with pytest.raises(FileNotFoundError, match="test_predictions.npz"):
            table1([f])

    @staticmethod
    def manifest(tmp_path, dataset: str, graphs: int, mean_nodes: float, left: float) -> str:
        """A dataset manifest with the test split's counts (what the dataset rule writes)."""
        test = {"graphs": graphs, "mean_nodes": mean_nodes, "left_share": left}
        path = tmp_path / dataset / "manifest.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"dataset": dataset, "counts": {"test": test}}))
        return str(path)

    def test_test_split_columns_from_the_manifests(self, files, tmp_path):
        """The manifests add the mean nodes per test graph and the test left share, after
        the existing columns, and two unbolded rows of the LaTeX table.
        """
        plain, plain_tex = table1(files, n_boot=100)
        manifests = [
            self.manifest(tmp_path, "ds1", 200, 1.25, 0.5),
            self.manifest(tmp_path, "ds4", 200, 3.5, 0.42),
        ]
        frame, tex = table1(files, n_boot=100, manifests=manifests)
        old = ["model", "dataset", "seeds", "test_graphs", "test_acc_mean", "test_acc_std"]
        old += ["ci_lo", "ci_hi", "half_width"]
        assert list(frame.columns) == list(plain.columns) == [*old, *SPLIT_COLUMNS]
        assert list(SPLIT_COLUMNS) == ["test_mean_nodes", "test_left_share"]
        assert plain.test_mean_nodes.isna().all() and "nodes / graph" not in plain_tex
        ds4 = frame[frame.dataset == "ds4"]
        assert (ds4.test_mean_nodes == 3.5).all() and (ds4.test_left_share == 0.42).all()
        assert "nodes / graph & 1.25 & 3.50" in tex and "left share & 0.500 & 0.420" in tex
        assert "\\textbf{3.50}" not in tex

    def test_manifest_of_another_build_is_named(self, files, tmp_path):
        manifests = [self.manifest(tmp_path, "ds1", 150, 1.0, 0.5)]
        with pytest.raises(ValueError, match="ds1/manifest.json: .* 150 graphs"):
            table1(files, n_boot=10, manifests=manifests)

    def test_format(self):
        assert format_mean_std([0.5]) == "0.500"
        assert format_mean_std([]) == "--"


class TestBestMask:
    """Bold masks by column or by row, with excluded oracle rows."""

    def test_exclude(self):
        m = pd.DataFrame({"a": [1.0, 3.0, 2.0]}, index=["x", "oracle", "z"])
        assert best_mask(m, exclude=["oracle"])["a"].tolist() == [False, False, True]
        assert best_mask(m, higher_is_better=False)["a"].tolist() == [True, False, False]
        rows = best_mask(pd.DataFrame([[1.0, 2.0]], columns=["p", "q"]), False, axis=1)
        assert rows.iloc[0].tolist() == [True, False]


class TestRolloutMetrics:
    """Acc, APL, SR and FT on episodes with known answers."""

    @pytest.fixture
    def episodes(self):
        return pd.DataFrame(
            [
                _episode("left", 0, True, 12.0, [(1, 1), (1, -1)]),
                _episode("right", 0, True, 10.0, [(-1, -1)]),
                _episode("left", 1, False, 30.0, [(1, 1)]),
                _episode("right", 1, True, 20.0, [(-1, 1)]),
            ]
        )

    def test_flowtime(self, episodes):
        """FT uses the shortest successful path of any policy on the same episode."""
        df = add_flowtime(episodes)
        ft = dict(zip(zip(df.policy, df.scene, strict=True), df.ft, strict=True))
        assert ft[("left", 0)] == pytest.approx(0.2) and ft[("right", 0)] == 0.0
        assert np.isnan(ft[("left", 1)]) and ft[("right", 1)] == 0.0
        assert df.solved_by_all.tolist() == [True, True, False, False]

    def test_metrics(self, episodes):
        """Point values and bootstrap intervals that contain them."""
        m = policy_metrics(episodes, n_boot=200, seed=0).set_index("policy")
        assert m.loc["left", "acc"] == pytest.approx(2 / 3)
        assert m.loc["right", "acc"] == pytest.approx(1 / 2)
        assert m.loc["left", "sr"] == 0.5 and m.loc["right", "sr"] == 1.0
        assert m.loc["left", "apl"] == 12.0 and m.loc["right", "apl"] == 15.0
        assert m.loc["left", "apl_common"] == 12.0 and m.loc["right", "apl_common"] == 10.0
        for p in ("left", "right"):
            assert m.loc[p, "sr_lo"] <= m.loc[p, "sr"] <= m.loc[p, "sr_hi"]

    def test_tables(self, episodes):
        """Table II shows every policy row; Table III averages the moving robots per map."""
        both = pd.concat([episodes, episodes.assign(task="II")])
        tex = table2(policy_metrics(both, n_boot=50), "tiny", 2)
        assert "turn left" in tex and "turn right" in tex and "Task II" in tex
        means, tex3 = table3(both, maps=2, policies=["left", "right", "giwt"], profile="tiny")
        assert list(means.columns) == ["turn left", "turn right"]  # giwt: no episodes
        assert means.loc["1", "turn left"] == pytest.approx(11.0)  # mean(12, 10)
        assert means.loc["2", "turn left"] == pytest.approx(10.0)  # observed did not arrive
        assert means.loc["average", "turn right"] == pytest.approx((10 + 15) / 2)
        assert "\\textbf{" in tex3


class TestEvalMaps:
    """Evaluation seeds are disjoint from training seeds; map types are drawn evenly."""

    def test_disjoint(self, cfg_global):
        train_max = cfg_global.data.seed + 1_000_000 * 7
        assert eval_scene_seed(cfg_global, "I", 0) > train_max
        assert eval_scene_seed(cfg_global, "I", 5) != eval_scene_seed(cfg_global, "II", 5)
        assert [eval_map_type(k) for k in range(6)] == list("ABCABC")

    def test_count_per_task(self, cfg, tmp_path):
        """A per-task eval.maps_per_task writes each task its own number of maps.

        A task's first maps do not depend on how many follow: more maps extend the set.
        """
        from omegaconf import OmegaConf

        from giwt.sim.evaluate import generate_eval_scenes

        cfg.eval.maps_per_task = OmegaConf.create({"I": 3, "II": 1})
        written = {t: generate_eval_scenes(cfg, t, tmp_path / t) for t in ("I", "II")}
        assert {t: len(p) for t, p in written.items()} == {"I": 3, "II": 1}
        cfg.eval.maps_per_task = 2
        again = generate_eval_scenes(cfg, "I", tmp_path / "again")
        assert [p.read_bytes() for p in again] == [p.read_bytes() for p in written["I"][:2]]


def test_fov_sweep_frame(tmp_path):
    """Sweep points are read from the runs' metrics, sorted by dataset, model, radius."""
    from giwt.report.tables import fov_sweep_frame

    files = []
    for r, acc in ((2.5, 0.8), (1.0, 0.7)):
        f = tmp_path / f"m{r}.json"
        f.write_text(
            json.dumps(
                {
                    "r_fov": r,
                    "model": "giwt",
                    "dataset": "ds4",
                    "seed": 0,
                    "test_acc": acc,
                    "val_acc": acc,
                    "train_graphs": 5,
                    "test_graphs": 2,
                }
            )
        )
        files.append(f)
    frame = fov_sweep_frame(files)
    assert frame.r_fov.tolist() == [1.0, 2.5] and frame.test_acc.tolist() == [0.7, 0.8]


def test_table_csv_keeps_only_a_labelling_index(tmp_path):
    """A table frame with a 0..n-1 index gets no row-number column in its CSV; one whose
    index names the rows keeps it.
    """
    from giwt.report.tables import write_table

    plain = pd.DataFrame({"model": ["cnn", "giwt"], "acc": [0.8, 0.9]})
    write_table(tmp_path / "plain.tex", plain, "tex")
    assert (tmp_path / "plain.csv").read_text().splitlines()[0] == "model,acc"
    labelled = plain.set_index("model")
    write_table(tmp_path / "labelled.tex", labelled, "tex")
    assert pd.read_csv(tmp_path / "labelled.csv", index_col=0).equals(labelled)
    assert (tmp_path / "labelled.tex").read_text() == "tex"
