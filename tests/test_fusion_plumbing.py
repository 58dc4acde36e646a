"""The plumbing check: a teammate whose map carries the label, the information reaching the
decision through a graph model, its table and its jobs.

See docs/design.md#plumbing-check.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import job_counts

from giwt.config import compose_cfg
from giwt.data.nodes import append_neighbour, neighbour_counts, node_slots
from giwt.data.plumbing import (
    CENTRE_CELL,
    SPLITS,
    draw_positions,
    label_mark,
    reachable_cells,
    with_label_neighbour,
    write_label_splits,
)
from giwt.data.store import GraphStore
from giwt.report.fusion_plumbing import plumbing_table
from giwt.sensing import cell_index
from giwt.train.predictions import write_predictions

SIZE = 21  # map cells: 2 r_fov / res + 1 at r_fov = 2.5 m, res = 0.25 m
R_COM = 2.5  # [m]
MARK = 5


def make_store(counts, seed=0, blank_root=False, labels=None) -> GraphStore:
    """Star graphs with ``counts`` neighbours, random 0/1 maps (node 0 blank if asked),
    positions within r_com and random labels (or ``labels``)."""
    rng = np.random.default_rng(seed)
    counts = np.asarray(counts)
    ptr = np.concatenate([[0], np.cumsum(counts + 1)]).astype(np.int64)
    n, nodes = len(counts), int(ptr[-1])
    attrs = {"r_fov": 2.5, "r_com": R_COM, "map_size": SIZE, "resolution": 0.25, "beams": 8}
    maps = (rng.random((nodes, 2, SIZE, SIZE)) < 0.3).astype(np.uint8)
    if blank_root:
        maps[ptr[:-1]] = 0
    dist = rng.uniform(0.5, R_COM, nodes - n).astype(np.float32)
    bearing = rng.uniform(-np.pi, np.pi, nodes - n).astype(np.float32)
    xy = np.stack([dist * np.cos(bearing), dist * np.sin(bearing)], axis=1)
    cell = np.full(nodes, CENTRE_CELL, dtype=np.int8)
    graph, slot = node_slots(ptr)
    cell[slot > 0] = cell_index(xy, R_COM)
    robot_ids = (slot + graph % 3).astype(np.int16)  # node 0 is robot graph % 3
    y = rng.integers(0, 2, n) if labels is None else np.asarray(labels)
    meta = {
        "y": y.astype(np.int64),
        "path_length": np.ones(n, dtype=np.float32),
        "scene_seed": np.arange(n, dtype=np.int64),
        "scene_index": np.arange(n, dtype=np.int64),
        "snapshot": np.zeros(n, dtype=np.int64),
        "robot": (np.arange(n) % 3).astype(np.int64),
        "pos": np.zeros((n, 2), dtype=np.float32),
        "goal": np.ones((n, 2), dtype=np.float32),
    }
    return GraphStore(attrs, maps, cell, robot_ids, dist, bearing, ptr, meta)


COUNTS = [0, 1, 2, 3, 1, 0, 2, 4, 1, 2]


def columns(store: GraphStore) -> dict[str, np.ndarray]:
    """Copies of every array of a store, for comparing before and after."""
    out = {k: np.array(getattr(store, k)) for k in ("maps", "cell", "robot_ids", "dist")}
    out.update(bearing=np.array(store.bearing), node_ptr=np.array(store.node_ptr))
    out.update({f"meta_{k}": np.array(v) for k, v in store.meta.items()})
    return out


class TestLabelNeighbour:
    """The augmented store: originals kept, one consistent new teammate per graph."""

    def test_original_nodes_and_edges_byte_identical(self):
        store = make_store(COUNTS)
        before = columns(store)
        out = with_label_neighbour(store, 3, MARK)
        assert np.array_equal(neighbour_counts(out.node_ptr), np.asarray(COUNTS) + 1)
        old_ptr, new_ptr = before["node_ptr"], out.node_ptr
        for g in range(len(COUNTS)):
            a, b = old_ptr[g], old_ptr[g + 1]
            c = new_ptr[g]
            for key in ("maps", "cell", "robot_ids"):
                new, old = getattr(out, key)[c : c + b - a], before[key][a:b]
                assert new.dtype == old.dtype and new.tobytes() == old.tobytes(), (key, g)
            for key in ("dist", "bearing"):
                new = getattr(out, key)[c - g : c - g + b - a - 1]
                assert new.tobytes() == before[key][a - g : b - g - 1].tobytes(), (key, g)
        for k, v in store.meta.items():
            assert np.array_equal(out.meta[k], v), k
        assert out.attrs == store.attrs
        after = columns(store)  # the input store itself is left as it was
        assert all(np.array_equal(before[k], after[k]) for k in before)

    def test_new_node_is_a_consistent_new_robot(self):
        store = make_store(COUNTS * 5, seed=1)
        out = with_label_neighbour(store, 0, MARK)
        last = out.node_ptr[1:] - 1  # the teammate comes after the graph's last neighbour
        edge = last - np.arange(1, len(store) + 1)
        dist, bearing = out.dist[edge].astype(np.float64), out.bearing[edge].astype(np.float64)
        xy = np.stack([dist * np.cos(bearing), dist * np.sin(bearing)], axis=1)
        assert np.array_equal(out.cell[last], cell_index(xy, R_COM))
        assert (dist <= R_COM).all() and (dist > 0).all()
        assert (out.cell[last] != CENTRE_CELL).all()
        new_id = out.robot_ids[last]
        assert len(set(new_id)) == 1 and int(new_id[0]) not in set(store.robot_ids.tolist())
        for g in range(len(store)):  # neighbours stay in ascending robot index
            assert (np.diff(out.robot_ids[out.node_ptr[g] + 1 : out.node_ptr[g + 1]]) > 0).all()

    def test_deterministic_and_seeded(self):
        store = make_store(COUNTS, seed=2)
        one, two = with_label_neighbour(store, 5, MARK), with_label_neighbour(store, 5, MARK)
        for key, v in columns(one).items():
            assert np.array_equal(v, columns(two)[key]), key
        other = with_label_neighbour(store, 6, MARK)
        assert not np.array_equal(one.dist, other.dist)

    def test_mark_encodes_the_label(self):
        """Every occupied cell of the teammate's map lies on the turn's side of the centre
        row: above it (+y, left) for a left label, below it for a right one."""
        store = make_store(COUNTS * 3, seed=4)
        out = with_label_neighbour(store, 1, MARK)
        centre = SIZE // 2
        for g, y in enumerate(store.meta["y"]):
            m = out.maps[out.node_ptr[g + 1] - 1]
            rows, _ = np.nonzero(m[0])
            assert len(rows) == MARK * MARK and not m[1].any(), g
            assert (rows > centre).all() if y == 0 else (rows < centre).all(), g

    def test_marks_of_the_two_labels_mirror(self):
        maps = label_mark(np.array([0, 1]), SIZE, MARK)
        assert np.array_equal(maps[0, 0], maps[1, 0][::-1])
        with pytest.raises(ValueError, match="does not fit"):
            label_mark(np.array([0]), SIZE, SIZE // 2 + 1)

    def test_reachable_cells_by_dense_sampling(self):
        """The cells that hold some point within r_com, found on a fine grid of points."""
        s = np.linspace(-R_COM, R_COM, 701)
        xy = np.stack(np.meshgrid(s, s), -1).reshape(-1, 2)
        inside = xy[np.hypot(xy[:, 0], xy[:, 1]) < R_COM]
        want = sorted(set(cell_index(inside, R_COM).tolist()) - {CENTRE_CELL})
        assert reachable_cells(R_COM).tolist() == want and len(want) == 44

    def test_every_reachable_cell_is_drawn(self):
        cell, dist, _ = draw_positions(np.random.default_rng(0), 4000, R_COM)
        assert set(cell.tolist()) == set(reachable_cells(R_COM).tolist())
        assert (dist <= R_COM).all()

    def test_refuses_a_store_without_r_com(self):
        store = make_store([1, 0])
        del store.attrs["r_com"]
        with pytest.raises(ValueError, match="r_com"):
            with_label_neighbour(store, 0, MARK)

    def test_append_neighbour_checks_its_columns(self):
        store = make_store([1, 0])
        blank = np.zeros((2, 2, SIZE, SIZE), np.uint8)
        with pytest.raises(ValueError, match="one entry per graph"):
            append_neighbour(store, blank[:1], [1, 1], [9, 9], [1.0, 1.0], [0.0, 0.0])

    def test_written_splits_round_trip(self, tmp_path):
        sources, outputs = {}, {}
        for k, split in enumerate(SPLITS):
            sources[split] = tmp_path / "in" / f"{split}.npz"
            outputs[split] = tmp_path / "out" / f"{split}.npz"
            make_store(COUNTS, seed=k).save(sources[split])
        balance = write_label_splits(sources, outputs, mark=MARK, seed=7)
        for k, split in enumerate(SPLITS):
            got = GraphStore.load(outputs[split])
            want = with_label_neighbour(GraphStore.load(sources[split]), (7, k), MARK)
            for key, v in columns(want).items():
                assert np.array_equal(v, columns(got)[key]), (split, key)
            assert got.attrs == want.attrs and balance[split] == want.label_balance()
        with pytest.raises(ValueError, match="not"):
            write_label_splits({"train": sources["train"]}, outputs, mark=MARK)


def train_cfg(tmp_path: Path, model: str):
    """The tiny profile on 21 x 21 maps, CPU, MLflow off, reading tmp_path/plumbing."""
    return compose_cfg(
        [
            "profile=tiny",
            "data=ds4",
            f"model={model}",
            f"paths.root_dir={tmp_path}",
            f"paths.data_dir={tmp_path / 'plumbing'}",
            "sensor.map_resolution=0.25",
            f"fusion.plumbing.mark={MARK}",
            "trainer.device=cpu",
            "trainer.max_epochs=8",
            "trainer.patience=8",
            "logger.enabled=false",
        ]
    )


class TestInformationFlows:
    """Node 0's maps are blank: only the teammate's map says which way to turn."""

    @pytest.fixture(scope="class")
    def splits(self, tmp_path_factory):
        """Augmented train/val/test splits of 240/60/60 graphs, labels balanced."""
        root = tmp_path_factory.mktemp("plumbing")
        rng = np.random.default_rng(0)
        for k, (split, n) in enumerate((("train", 240), ("val", 60), ("test", 60))):
            labels = np.arange(n) % 2
            store = make_store(rng.integers(0, 3, n), seed=k, blank_root=True, labels=labels)
            out = root / "plumbing" / "datasets" / "ds4" / "r2.5" / f"{split}.npz"
            with_label_neighbour(store, (0, k), MARK).save(out)
        return root

    @pytest.mark.parametrize("model", ["giwt", "giwt_root"])
    def test_a_graph_model_reads_the_teammate(self, splits, tmp_path, model):
        from giwt.train.loop import train

        metrics, _ = train(train_cfg(splits, model), tmp_path / model)
        assert metrics["test_acc"] >= 0.95, metrics["history"]

    def test_the_cnn_cannot(self, splits, tmp_path):
        """Blank node-0 maps give the CNN one output for every graph: its accuracy is the
        share of one label of the balanced test split."""
        from giwt.train.loop import train

        metrics, _ = train(train_cfg(splits, "cnn"), tmp_path / "cnn")
        assert metrics["test_acc"] == 0.5


def write_run(root: Path, model: str, seed: int, label: np.ndarray, correct) -> str:
    """A training run's metrics.json and test predictions on ds4 under ``root``."""
    correct = np.asarray(correct, dtype=np.uint8)
    run = root / model / f"seed{seed}"
    run.mkdir(parents=True)
    predicted = np.where(correct == 1, label, 1 - label).astype(np.uint8)
    write_predictions(
        run / "test_predictions.npz",
        {
            "index": np.arange(len(label)),
            "label": label.astype(np.uint8),
            "predicted": predicted,
            "correct": correct,
            "scene_seed": np.arange(len(label)),
        },
    )
    metrics = {"dataset": "ds4", "model": model, "seed": seed, "test_acc": correct.mean()}
    (run / "metrics.json").write_text(json.dumps(metrics))
    return str(run / "metrics.json")


class TestTable:
    """Accuracy per model and seed, the mean, Table I beside it and the threshold."""

    N = 40

    @pytest.fixture
    def test_split(self, tmp_path):
        path = tmp_path / "test.npz"
        make_store([1] * self.N, labels=np.arange(self.N) % 2).save(path)
        return path

    def runs(self, tmp_path, which, outcomes):
        label = np.arange(self.N) % 2
        return [
            write_run(tmp_path / which, m, s, label, c) for (m, s), c in sorted(outcomes.items())
        ]

    def test_rows_and_verdicts(self, tmp_path, test_split):
        n = self.N
        good = {s: np.r_[np.ones(n - s - 1), np.zeros(s + 1)] for s in (0, 1)}  # 39, 38 of 40
        half = np.arange(n) % 2  # right on the odd graphs
        plumb = self.runs(
            tmp_path,
            "plumb",
            {**{("giwt_best", s): good[s] for s in (0, 1)}, ("cnn", 0): half, ("cnn", 1): half},
        )
        one_more = np.where(np.arange(n) == 0, 1, half)  # 21 of 40
        base = self.runs(
            tmp_path,
            "base",
            {
                ("giwt_best", 0): half,
                ("giwt_best", 1): half,
                ("cnn", 0): one_more,
                ("cnn", 1): half,
            },
        )
        frame, tex = plumbing_table(plumb, base, test_split, 0.95, "tiny", n_boot=200, seed=0)
        rows = frame.set_index(["model", "seed"])
        assert rows.loc[("giwt_best", "0"), "acc"] == pytest.approx(39 / 40)
        assert rows.loc[("giwt_best", "1"), "acc"] == pytest.approx(38 / 40)
        assert rows.loc[("giwt_best", "mean"), "acc"] == pytest.approx(77 / 80)
        assert rows.loc[("giwt_best", "mean"), "diff"] == pytest.approx(77 / 80 - 0.5)
        assert rows.loc[("cnn", "0"), "table1_acc"] == pytest.approx(21 / 40)
        assert rows.loc[("cnn", "mean"), "diff"] == pytest.approx(-1 / 80)
        assert list(rows.passes) == [False, False, False, True, True, True]  # cnn, giwt_best
        for key in ("acc", "table1_acc", "diff"):
            assert (frame[f"{key}_lo"] <= frame[key]).all() and (
                frame[key] <= frame[f"{key}_hi"]
            ).all()
        assert "reaches 0.95" in tex and "GIWT (best on val), mean over seeds" in tex

    def test_refuses_a_run_without_table1(self, tmp_path, test_split):
        ones = np.ones(self.N)
        plumb = self.runs(tmp_path, "plumb", {("cnn", 0): ones, ("cnn", 1): ones})
        base = self.runs(tmp_path, "base", {("cnn", 0): ones})
        with pytest.raises(ValueError, match=r"no Table I run of cnn for seed\(s\) \[1\]"):
            plumbing_table(plumb, base, test_split, 0.95, n_boot=50)

    def test_refuses_another_split(self, tmp_path, test_split):
        ones = np.ones(self.N)
        plumb = self.runs(tmp_path, "plumb", {("cnn", 0): ones})
        base = self.runs(tmp_path, "base", {("cnn", 0): ones})
        other = tmp_path / "other.npz"
        make_store([1] * self.N, labels=1 - np.arange(self.N) % 2).save(other)
        with pytest.raises(ValueError, match="labels differ"):
            plumbing_table(plumb, base, other, 0.95, n_boot=50)


def test_config_refuses_a_mark_that_does_not_fit():
    from giwt.config import ConfigError

    with pytest.raises(ConfigError, match="fusion.plumbing.mark"):
        compose_cfg(["fusion.plumbing.mark=51"])
    with pytest.raises(ConfigError, match="fusion.plumbing.dataset"):
        compose_cfg(["fusion.plumbing.dataset=ds9"])


class TestWorkflow:
    """The check's jobs: in the `fusion` target, reading the augmented splits, not in `all`."""

    def test_fusion_schedules_the_check_and_all_does_not(self, tiny_dry_run):
        out = tiny_dry_run("fusion")
        jobs = job_counts(out)
        models = compose_cfg(["profile=tiny"]).fusion.plumbing.models
        assert jobs["plumbing_data"] == 1 and jobs["fusion_plumbing"] == 1, jobs
        assert jobs["plumbing_train"] == len(models), jobs
        commands = [line for line in out.stdout.splitlines() if "giwt.train.seeds" in line]
        for m in models:  # each trains on the augmented splits into its own run tree
            (command,) = [c for c in commands if f"results/runs/plumbing/ds4/{m} " in c]
            assert "paths.data_dir=data/plumbing " in command and f"model={m} " in command
            assert "trainer.experiment=plumbing " in command, command
        assert "plumbing" not in tiny_dry_run("all").stdout
