"""Table I by neighbour strata on hand-built test splits and predictions.

See docs/design.md#neighbour-strata.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import graph_meta

from giwt.data.store import GraphStore
from giwt.report.fusion import (
    STRATA,
    neighbour_strata,
    position_of,
    split_strata,
    table1_by_neighbours,
)

#: Neighbour bearings [deg] of each graph of the ds1 test split (node 0 first).
DS1 = [[], [0.0], [90.0], [170.0, -30.0], [-160.0], [], [100.0, -100.0, 120.0]]
#: The graphs of each stratum of DS1.
DS1_STRATA = {
    "0": [0, 5],
    "1": [1, 2, 4],
    "2": [3],
    "3+": [6],
    "ahead": [1, 3],
    "abreast": [2, 6],
    "behind": [3, 4],
}
#: CNN wrong on every 1-neighbour graph (1, 2, 4), right elsewhere; GIWT always right.
CNN_DS1 = [1, 0, 0, 1, 0, 1, 1]


def write_store(path, bearings_deg, labels=None) -> str:
    """A test split of star graphs with the given neighbour bearings (labels: g % 2)."""
    n = len(bearings_deg)
    sizes = np.array([len(b) + 1 for b in bearings_deg])
    nodes, edges = int(sizes.sum()), int(sizes.sum()) - n
    store = GraphStore(attrs={"r_fov": 2.5, "map_size": 3, "resolution": 1.0, "beams": 8})
    store.maps = np.zeros((nodes, 2, 3, 3), dtype=np.uint8)
    store.cell = np.full(nodes, 24, dtype=np.int8)
    store.robot_ids = np.arange(nodes, dtype=np.int16)
    store.dist = np.ones(edges, dtype=np.float32)
    store.bearing = np.radians([b for bs in bearings_deg for b in bs]).astype(np.float32)
    store.node_ptr = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    y = np.arange(n) % 2 if labels is None else np.asarray(labels)
    store.meta = graph_meta(y)
    store.save(path)
    return str(path)


@pytest.fixture
def splits(tmp_path):
    """ds1 of :data:`DS1`; ds4 of three graphs without neighbours."""
    return {
        "ds1": write_store(tmp_path / "ds1_test.npz", DS1),
        "ds4": write_store(tmp_path / "ds4_test.npz", [[], [], []]),
    }


@pytest.fixture
def runs(fake_training_run):
    """Two seeds of CNN and GIWT on ds1 (:data:`CNN_DS1`) and ds4 (all right)."""
    files = []
    for seed in (0, 1):
        files.append(fake_training_run("cnn", "ds1", seed, CNN_DS1))
        files.append(fake_training_run("giwt", "ds1", seed, np.ones(7)))
        files.append(fake_training_run("cnn", "ds4", seed, np.ones(3)))
        files.append(fake_training_run("giwt", "ds4", seed, np.ones(3)))
    return files


class TestStrata:
    """Neighbour counts and positions read from a stored test split."""

    def test_position_by_bearing(self):
        """Ahead below 45 deg, behind above 135 deg, abreast in between, ends included."""
        deg = np.array([0, 44.9, 45, 90, 135, 135.1, 180, -30, -45, -135, -170])
        got = position_of(np.radians(deg))
        assert list(got) == [
            "ahead",
            "ahead",
            "abreast",
            "abreast",
            "abreast",
            "behind",
            "behind",
            "ahead",
            "abreast",
            "abreast",
            "behind",
        ]
        assert position_of(np.array([math.pi])).tolist() == ["behind"]

    def test_exact_strata_of_a_store(self, splits):
        label, strata = split_strata(splits["ds1"])
        assert label.tolist() == [0, 1, 0, 1, 0, 1, 0]
        assert set(strata) == set(STRATA)
        for name, graphs in DS1_STRATA.items():
            assert np.flatnonzero(strata[name]).tolist() == graphs, name

    def test_count_strata_partition_the_graphs(self, splits):
        _, strata = split_strata(splits["ds1"])
        counts = np.stack([strata[s] for s in ("0", "1", "2", "3+")])
        assert (counts.sum(axis=0) == 1).all()

    def test_not_a_star_graph_store(self):
        with pytest.raises(ValueError, match="not a star-graph store"):
            neighbour_strata(np.array([0, 2, 3]), np.zeros(3))

    def test_missing_split_is_named(self, tmp_path):
        with pytest.raises(FileNotFoundError, match="nosuch.npz"):
            split_strata(tmp_path / "nosuch.npz")

    def test_not_a_store_is_named(self, tmp_path):
        bad = tmp_path / "bad.npz"
        np.savez(bad, something=np.zeros(3))
        with pytest.raises(ValueError, match="bad.npz: not a giwt graph store"):
            split_strata(bad)


class TestTable:
    """Each graph model minus CNN per dataset and stratum, with the stratum's graphs."""

    def test_counts_and_paired_differences(self, runs, splits):
        frame, tex = table1_by_neighbours(
            runs, splits, models=["cnn", "gat", "giwt"], profile="tiny", n_boot=200, seed=0
        )
        # GAT has no runs and CNN is the baseline: GIWT is the one row per stratum
        assert set(frame.model) == {"giwt"} and set(frame.baseline) == {"cnn"}
        ds1 = frame[frame.dataset == "ds1"].set_index("stratum")
        assert list(ds1.index) == list(STRATA)
        for name, graphs in DS1_STRATA.items():
            assert ds1.loc[name, "test_graphs"] == len(graphs), name
        assert (ds1.seeds == 2).all()
        # CNN is wrong on every 1-neighbour graph where GIWT is right: nothing to resample
        one = ds1.loc["1"]
        assert one.diff_mean == one.ci_lo == one.ci_hi == 1.0 and one.excludes_zero
        zero = ds1.loc["0"]
        assert zero.diff_mean == zero.ci_lo == zero.ci_hi == 0.0 and not zero.excludes_zero
        # one graph each: the difference without an interval
        for name in ("2", "3+"):
            assert ds1.loc[name, "diff_mean"] == 0.0, name
            assert np.isnan(ds1.loc[name, "ci_lo"]) and np.isnan(ds1.loc[name, "ci_hi"]), name
        # one of the two graphs of each position stratum is a 1-neighbour graph
        for name in ("ahead", "abreast", "behind"):
            row = ds1.loc[name]
            assert row.diff_mean == pytest.approx(0.5), name
            assert 0.0 <= row.ci_lo <= 0.5 <= row.ci_hi <= 1.0, name
        assert "profile tiny" in tex and "table:paired_by_neighbours" in tex
        assert "1 neighbour: GIWT" in tex and "3+ neighbours: graphs" in tex

    def test_empty_strata_get_empty_cells(self, runs, splits, tmp_path):
        frame, tex = table1_by_neighbours(runs, splits, n_boot=100)
        ds4 = frame[frame.dataset == "ds4"].set_index("stratum")
        assert ds4.loc["0", "test_graphs"] == 3 and ds4.loc["0", "diff_mean"] == 0.0
        for name in ("1", "2", "3+", "ahead", "abreast", "behind"):
            row = ds4.loc[name]
            assert row.test_graphs == 0 and not row.excludes_zero, name
            assert np.isnan([row.diff_mean, row.ci_lo, row.ci_hi]).all(), name
        out = tmp_path / "table.csv"
        frame.to_csv(out, index=False)
        line = next(x for x in out.read_text().splitlines() if x.startswith("ds4,behind"))
        assert line == "ds4,behind,position,0,giwt,cnn,2,,,,False"

    def test_misaligned_labels_name_the_file(self, runs, splits, tmp_path):
        flipped = [1 - (g % 2) if g == 3 else g % 2 for g in range(7)]
        splits["ds1"] = write_store(tmp_path / "other.npz", DS1, labels=flipped)
        with pytest.raises(ValueError, match=r"ds1/cnn/seed0/test_predictions\.npz.*other\.npz"):
            table1_by_neighbours(runs, splits, n_boot=10)

    def test_another_graph_count_names_the_file(self, runs, splits, tmp_path):
        splits["ds1"] = write_store(tmp_path / "short.npz", DS1[:6])
        with pytest.raises(ValueError, match=r"test_predictions\.npz: 7 predictions.*6 graphs"):
            table1_by_neighbours(runs, splits, n_boot=10)

    def test_unknown_model(self, runs, splits):
        with pytest.raises(ValueError, match="unknown model.*transformer.*known: cnn"):
            table1_by_neighbours(runs, splits, models=["cnn", "transformer"], n_boot=10)

    def test_missing_split(self, runs, splits):
        del splits["ds4"]
        with pytest.raises(ValueError, match="no test split given for ds4"):
            table1_by_neighbours(runs, splits, n_boot=10)

    def test_missing_baseline(self, fake_training_run, splits):
        runs = [fake_training_run("giwt", "ds1", 0, np.ones(7))]
        with pytest.raises(ValueError, match="giwt and cnn on ds1: the baseline has no run"):
            table1_by_neighbours(runs, splits, n_boot=10)
