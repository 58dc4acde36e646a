"""The split protocol (docs/design.md#splits-by-map): the same datasets split by map and by
sample, the table on hand-built runs and stores, and its place in the workflow.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from giwt.config import ConfigError, compose_cfg
from giwt.data.generate import merge_shards
from giwt.data.store import GraphStore
from giwt.report.split_protocol import ProtocolRuns, seen_maps, split_protocol, store_columns
from giwt.report.tables import table1, table1_paired

#: The graphs' map index in the hand-built stores: the by-map test split holds maps 3 and 4,
#: the by-sample one maps 0, 1 and 2 (also in training) and 5 and 6 (not).
TRAIN_MAPS = [0, 0, 1, 2, 2]
MAP_TEST_MAPS = [3, 3, 4, 4]
SAMPLE_TEST_MAPS = [0, 1, 5, 6, 2]


def write_store(path: Path, scene_index, label=None) -> str:
    """A store of one-node graphs on the given maps; the labels alternate 0, 1 (as the
    predictions of ``fake_training_run``) unless given."""
    scene_index = np.asarray(scene_index, dtype=np.int64)
    g = len(scene_index)
    store = GraphStore(attrs={"map_size": 3})
    store.maps = np.zeros((g, 2, 3, 3), dtype=np.uint8)
    store.cell = np.full(g, 24, dtype=np.int8)
    store.robot_ids = np.zeros(g, dtype=np.int16)
    store.dist = np.zeros(0, dtype=np.float32)
    store.bearing = np.zeros(0, dtype=np.float32)
    store.node_ptr = np.arange(g + 1, dtype=np.int64)
    store.meta = {
        "y": np.arange(g) % 2 if label is None else np.asarray(label),
        "path_length": np.ones(g, dtype=np.float32),
        "scene_seed": 1000 + scene_index,
        "scene_index": scene_index,
        "snapshot": np.zeros(g, dtype=np.int64),
        "robot": np.arange(g, dtype=np.int64),
        "pos": np.zeros((g, 2), dtype=np.float32),
        "goal": np.zeros((g, 2), dtype=np.float32),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    store.save(path)
    return str(path)


class TestMergeBySample:
    """The same shard merged by map keeps every map in one split; by sample it does not."""

    @pytest.fixture
    def merged(self, cfg, tmp_path):
        """One shard of 10 maps x 6 graphs, merged by map and by sample."""
        cfg.data.scenes = 10
        scene_index = np.repeat(np.arange(10), 6)
        shard = write_store(tmp_path / "shard0.npz", scene_index)
        out = {}
        for split_by in ("map", "sample"):
            cfg.data.split_by = split_by
            merge_shards(cfg, "ds4", [shard], tmp_path / split_by)
            out[split_by] = {
                s: GraphStore.load(tmp_path / split_by / f"{s}.npz").meta
                for s in ("train", "test", "val")
            }
        return out

    @staticmethod
    def splits_per_map(meta: dict) -> dict[int, set[str]]:
        """Each map index -> the splits holding one of its graphs."""
        out: dict[int, set[str]] = {}
        for split, m in meta.items():
            for k in m["scene_index"].tolist():
                out.setdefault(k, set()).add(split)
        return out

    def test_by_map_keeps_maps_whole(self, merged):
        per_map = self.splits_per_map(merged["map"])
        assert len(per_map) == 10 and all(len(s) == 1 for s in per_map.values())
        meta = merged["map"]
        assert not seen_maps(meta["test"]["scene_index"], meta["train"]["scene_index"]).any()

    def test_by_sample_shares_maps(self, merged):
        per_map = self.splits_per_map(merged["sample"])
        assert any(len(s) > 1 for s in per_map.values())
        meta = merged["sample"]
        assert seen_maps(meta["test"]["scene_index"], meta["train"]["scene_index"]).any()
        # the same 60 graphs, 3:1:1 by graph
        assert [len(meta[s]["y"]) for s in ("train", "test", "val")] == [36, 12, 12]
        keys = {
            (k, r) for m in meta.values() for k, r in zip(m["scene_index"], m["robot"], strict=True)
        }
        assert len(keys) == 60


class TestTable:
    """Accuracy and paired differences per protocol, checked by hand on tiny runs."""

    @pytest.fixture
    def write_run(self, fake_training_run, tmp_path):
        """``fake_training_run`` on ds4, moved under its protocol's own run tree."""

        def write(protocol: str, model: str, seed: int, correct) -> str:
            run = Path(fake_training_run(model, "ds4", seed, correct)).parent
            dest = tmp_path / protocol / model / f"seed{seed}"
            dest.parent.mkdir(parents=True, exist_ok=True)
            run.rename(dest)
            return str(dest / "metrics.json")

        return write

    @pytest.fixture
    def protocols(self, write_run, tmp_path):
        """By map: CNN right on 2 of 4 graphs a seed, GIWT (best) on 3 and 4. By sample:
        CNN on none of 5 graphs and GIWT (best) on all, in both seeds."""
        outcomes = {
            "map": {"cnn": [[1, 0, 1, 0], [1, 1, 0, 0]], "giwt_best": [[1, 1, 1, 0], [1] * 4]},
            "sample": {"cnn": [[0] * 5, [0] * 5], "giwt_best": [[1] * 5, [1] * 5]},
        }
        tests = {"map": MAP_TEST_MAPS, "sample": SAMPLE_TEST_MAPS}
        return {
            p: ProtocolRuns(
                [write_run(p, m, s, c) for m, runs in by_model.items() for s, c in enumerate(runs)],
                {"ds4": write_store(tmp_path / p / "train.npz", TRAIN_MAPS)},
                {"ds4": write_store(tmp_path / p / "test.npz", tests[p])},
            )
            for p, by_model in outcomes.items()
        }

    @staticmethod
    def row(frame: pd.DataFrame, protocol: str, model: str) -> pd.Series:
        rows = frame[(frame.split_by == protocol) & (frame.model == model)]
        assert len(rows) == 1, frame
        return rows.iloc[0]

    def test_accuracy_and_differences_by_hand(self, protocols):
        frame, tex = split_protocol(protocols, profile="tiny", n_boot=300, seed=0)
        assert len(frame) == 4
        cnn, best = self.row(frame, "map", "cnn"), self.row(frame, "map", "giwt_best")
        assert cnn.test_acc_mean == pytest.approx(0.5) and best.test_acc_mean == 0.875
        assert best.diff_mean == pytest.approx(0.375) and best.baseline == "cnn"
        assert best.diff_lo <= 0.375 <= best.diff_hi and cnn.ci_lo <= 0.5 <= cnn.ci_hi
        assert np.isnan(cnn.diff_mean) and cnn.baseline == "" and cnn.seeds == 2
        # by sample every seed agrees on every graph: nothing to resample
        cnn, best = self.row(frame, "sample", "cnn"), self.row(frame, "sample", "giwt_best")
        assert (cnn.test_acc_mean, cnn.ci_lo, cnn.ci_hi) == (0.0, 0.0, 0.0)
        assert (best.test_acc_mean, best.ci_lo, best.ci_hi) == (1.0, 1.0, 1.0)
        assert (best.diff_mean, best.diff_lo, best.diff_hi) == (1.0, 1.0, 1.0)
        assert best.excludes_zero is True
        assert "by map" in tex and "by sample" in tex and "Dataset 4" in tex
        assert "GIWT (best on val) - CNN" in tex and "table:split_protocol" in tex
        assert "+1.000 {\\scriptsize [+1.000, +1.000]}" in tex and "profile tiny, 2 seeds" in tex

    def test_test_graphs_and_seen_maps(self, protocols):
        """By map no test graph is on a training map; by sample 3 of 5 are (maps 0, 1, 2)."""
        frame, tex = split_protocol(protocols, n_boot=50)
        for p, graphs, maps, seen in (("map", 4, 2, 0.0), ("sample", 5, 5, 0.6)):
            rows = frame[frame.split_by == p]
            assert (rows.test_graphs == graphs).all() and (rows.test_maps == maps).all()
            assert rows.seen_map_share.to_numpy() == pytest.approx([seen, seen])
        assert re.search(r"on a training map & 0\.000 & 0\.600", tex), tex

    def test_by_map_equals_table1(self, protocols):
        """The by-map side is Table I and the paired Table I on the same runs."""
        frame, _ = split_protocol(protocols, n_boot=300, seed=3)
        files = protocols["map"].metrics
        t1, paired = (
            table1(files, n_boot=300, seed=3)[0],
            table1_paired(files, n_boot=300, seed=3)[0],
        )
        for model in ("cnn", "giwt_best"):
            ours, theirs = self.row(frame, "map", model), t1[t1.model == model].iloc[0]
            assert (ours.test_acc_mean, ours.ci_lo, ours.ci_hi) == (
                theirs.test_acc_mean,
                theirs.ci_lo,
                theirs.ci_hi,
            )
        ours, theirs = self.row(frame, "map", "giwt_best"), paired.iloc[0]
        assert (ours.diff_mean, ours.diff_lo, ours.diff_hi) == (
            theirs.diff_mean,
            theirs.ci_lo,
            theirs.ci_hi,
        )

    def test_deterministic(self, protocols):
        first, second = split_protocol(protocols, n_boot=200), split_protocol(protocols, n_boot=200)
        pd.testing.assert_frame_equal(first[0], second[0])
        assert first[1] == second[1]

    def test_models_restrict_the_rows(self, protocols):
        frame, tex = split_protocol(protocols, models=["cnn"], n_boot=20)
        assert set(frame.model) == {"cnn"} and " - CNN" not in tex

    def test_a_split_by_map_sharing_a_map_is_refused(self, protocols, tmp_path):
        leaky = write_store(tmp_path / "leaky.npz", [3, 3, 4, 0])
        bad = {**protocols, "map": protocols["map"]._replace(test={"ds4": leaky})}
        with pytest.raises(ValueError, match="leaky.npz: 1 test graphs lie on maps"):
            split_protocol(bad, n_boot=10)

    def test_predictions_of_another_split_are_named(self, protocols, tmp_path):
        other = write_store(tmp_path / "other.npz", [3, 3, 4])
        bad = {**protocols, "map": protocols["map"]._replace(test={"ds4": other})}
        with pytest.raises(ValueError, match=r"test_predictions\.npz: 4 predictions .* 3 graphs"):
            split_protocol(bad, n_boot=10)

    def test_missing_baseline_and_protocol_are_refused(self, protocols):
        no_cnn = [f for f in protocols["sample"].metrics if "/cnn/" not in f]
        bad = {**protocols, "sample": protocols["sample"]._replace(metrics=no_cnn)}
        with pytest.raises(ValueError, match="the baseline has no run"):
            split_protocol(bad, n_boot=10)
        with pytest.raises(ValueError, match="protocols .*'scene'"):
            split_protocol({"scene": protocols["map"]}, n_boot=10)
        with pytest.raises(ValueError, match="no train and test split given for ds4"):
            split_protocol({"map": protocols["map"]._replace(train={})}, n_boot=10)

    def test_store_columns_never_read_maps(self, tmp_path):
        path = write_store(tmp_path / "s.npz", [2, 5])
        (maps,) = store_columns(path, "meta_scene_index")
        assert maps.tolist() == [2, 5]
        with pytest.raises(FileNotFoundError, match="nosuch.npz"):
            store_columns(tmp_path / "nosuch.npz", "meta_y")
        (tmp_path / "bad.npz").write_bytes(b"not a zip")
        with pytest.raises(ValueError, match="bad.npz: not a giwt graph store"):
            store_columns(tmp_path / "bad.npz", "meta_y")


class TestConfig:
    """Bad values are refused at composition, naming the field."""

    def test_bad_split_by(self):
        with pytest.raises(ConfigError, match=r"data\.split_by='maybe'"):
            compose_cfg(["data.split_by=maybe"])

    def test_baseline_required(self):
        with pytest.raises(ConfigError, match=r"fusion\.split_protocol\.models.*'cnn'"):
            compose_cfg(["fusion.split_protocol.models=[sage,giwt_best]"])

    def test_one_source_of_seeds(self):
        """The by-sample runs train with trainer.seeds, the Table I runs' seeds."""
        assert "seeds" not in compose_cfg([]).fusion.split_protocol


def _jobs(out) -> dict[str, int]:
    """Job counts of a dry run's stats table."""
    assert out.returncode == 0, out.stderr[-3000:]
    rows = (line.split() for line in out.stdout.splitlines())
    return {r[0]: int(r[1]) for r in rows if len(r) == 2 and r[1].isdigit()}


def _commands(out, rule: str) -> list[str]:
    """The shell commands that a dry run with -p prints for ``rule``'s jobs."""
    blocks = out.stdout.split("\nrule ")[1:]
    prefix = "Shell command: "
    # a job whose params wait on a checkpoint's output may print "None" in a dry run
    return sorted(
        line[len(prefix) :]
        for b in blocks
        if b.startswith(f"{rule}:")
        for line in b.splitlines()
        if line.startswith(prefix) and line != f"{prefix}None"
    )


def test_fusion_schedules_the_split_protocol_and_all_does_not(tiny_dry_run):
    """`fusion` merges each split-protocol dataset by sample, trains each model on it (every
    seed in one job) and writes the table, reusing the Table I runs for the split by map;
    `all` has none of these jobs and the same Table I trainings (the fusion baselines'
    runs, in Table I's run tree, are the fusion target's own)."""
    cfg = compose_cfg(["profile=tiny"])
    sp = cfg.fusion.split_protocol
    fusion = tiny_dry_run("fusion")
    jobs = _jobs(fusion)
    assert jobs["dataset_by_sample"] == len(sp.datasets)
    assert jobs["train_by_sample"] == len(sp.datasets) * len(sp.models)
    assert jobs["split_protocol"] == 1
    by_sample = _commands(fusion, "train_by_sample")
    assert len(by_sample) == jobs["train_by_sample"], fusion.stdout[-2000:]
    for cmd in by_sample:
        assert "data.split_by=sample" in cmd and "paths.data_dir=data/split_sample" in cmd
        assert "trainer.experiment=split" in cmd and "trainer.group=split_sample-tiny" in cmd
    every = tiny_dry_run("all")
    assert not {"dataset_by_sample", "train_by_sample", "split_protocol"} & set(_jobs(every))
    assert "split_sample" not in every.stdout and "split_by" not in every.stdout
    table1_runs = set(_commands(every, "train"))
    baselines = [f"model={m} " for m in cfg.fusion.baselines.models]
    table1_in_fusion = [c for c in _commands(fusion, "train") if not any(b in c for b in baselines)]
    assert table1_in_fusion and set(table1_in_fusion) <= table1_runs
