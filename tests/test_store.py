"""Data stage storage: the compact graph store and its fast collation agree with PyG."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch_geometric.data import Batch, Data

from giwt.data.dataset import DatasetMismatchError, ExpertGraphDataset
from giwt.data.generate import split_of_scenes
from giwt.data.store import GraphStore

ATTRS = {"r_fov": 2.5, "map_size": 9, "resolution": 0.05, "beams": 360}


def _graph(rng: np.random.Generator, n: int) -> Data:
    return Data(
        x=torch.from_numpy(rng.integers(0, 2, (n, 2, 9, 9), dtype=np.uint8)),
        edge_index=torch.stack([torch.arange(1, n), torch.zeros(n - 1, dtype=torch.long)]),
        dist=torch.from_numpy(rng.uniform(0, 2.5, n - 1).astype(np.float32)),
        bearing=torch.from_numpy(rng.uniform(-3, 3, n - 1).astype(np.float32)),
        cell=torch.from_numpy(np.concatenate([[24], rng.integers(0, 49, n - 1)])),
        robot_ids=torch.arange(n),
        num_nodes=n,
    )


def _store(sizes, seed=0) -> tuple[GraphStore, list[Data]]:
    rng = np.random.default_rng(seed)
    store, graphs = GraphStore(attrs=dict(ATTRS)), []
    for g, n in enumerate(sizes):
        d = _graph(rng, n)
        graphs.append(d)
        store.append(
            d,
            y=g % 2,
            path_length=1.0 + g,
            scene_seed=100 + g // 2,
            scene_index=g // 2,
            snapshot=0,
            robot=g,
            pos=np.zeros(2),
            goal=np.ones(2),
        )
    return store.finalize(), graphs


class TestGraphStore:
    """Round trips and collation."""

    def test_get_matches_input(self):
        """store[g] gives back graph g: maps, edges j -> 0, dist, bearing, cells, label."""
        store, graphs = _store([1, 3, 2, 4])
        for g, d in enumerate(graphs):
            out = store[g]
            assert torch.equal(out.x, d.x) and torch.equal(out.edge_index, d.edge_index)
            assert torch.equal(out.dist, d.dist) and torch.equal(out.bearing, d.bearing)
            assert torch.equal(out.cell, d.cell) and int(out.y) == g % 2
            assert out.x.dtype == torch.uint8 and int(out.cell[0]) == 24

    def test_fast_batch_equals_pyg_collate(self):
        """store.batch(ids) equals Batch.from_data_list of the same graphs."""
        store, _ = _store([2, 1, 4, 3, 1])
        ids = np.array([3, 0, 4, 2])
        fast = store.batch(ids)
        ref = Batch.from_data_list([store[int(i)] for i in ids])
        for key in ("x", "edge_index", "dist", "bearing", "cell", "y", "batch", "ptr"):
            assert torch.equal(getattr(fast, key), getattr(ref, key)), key
        assert fast.num_graphs == 4

    def test_save_load_bytes_deterministic(self, tmp_path):
        """Saving twice gives byte-identical files; loading restores every array."""
        store, _ = _store([2, 3, 1])
        store.save(tmp_path / "a.npz")
        store.save(tmp_path / "b.npz")
        assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()
        back = GraphStore.load(tmp_path / "a.npz")
        assert back.attrs == ATTRS and len(back) == 3
        assert np.array_equal(back.maps, store.maps)
        assert np.array_equal(back.meta["y"], store.meta["y"])

    def test_select_and_concat(self):
        """Select keeps the chosen graphs in order; concat appends."""
        store, graphs = _store([2, 3, 1, 2])
        part = store.select(np.array([2, 0]))
        assert torch.equal(part[0].x, graphs[2].x) and torch.equal(part[1].x, graphs[0].x)
        both = GraphStore.concat([part, store])
        assert len(both) == 6 and torch.equal(both[3].x, graphs[1].x)


class TestSplits:
    """3:1:1 by map (docs/design.md#splits-by-map), deterministic, no map in two splits."""

    def test_ratio_and_disjoint(self):
        """Every map gets exactly one split; the counts follow 3:1:1."""
        assign = split_of_scenes(50, [3, 1, 1], seed=3)
        assert (assign == "train").sum() == 30
        assert (assign == "test").sum() == 10 and (assign == "val").sum() == 10
        assert np.array_equal(assign, split_of_scenes(50, [3, 1, 1], seed=3))
        assert not np.array_equal(assign, split_of_scenes(50, [3, 1, 1], seed=4))


class TestDataset:
    """The PyG dataset refuses missing, empty or mismatched splits by name."""

    def test_loads_and_pools(self, tmp_path):
        """Two files pool into one dataset."""
        for name, sizes in (("a", [2, 3]), ("b", [1])):
            _store(sizes)[0].save(tmp_path / f"{name}.npz")
        ds = ExpertGraphDataset([tmp_path / "a.npz", tmp_path / "b.npz"], {"r_fov": 2.5})
        assert len(ds) == 3 and ds[2].num_nodes == 1

    def test_mismatch_named(self, tmp_path):
        """A split built at another r_fov names both values."""
        _store([2])[0].save(tmp_path / "a.npz")
        with pytest.raises(DatasetMismatchError, match=r"r_fov=2.5.*r_fov=1.5"):
            ExpertGraphDataset([tmp_path / "a.npz"], {"r_fov": 1.5})

    def test_empty_and_missing(self, tmp_path):
        """An empty split and a missing file are refused with the file name."""
        GraphStore(attrs=dict(ATTRS)).finalize().save(tmp_path / "e.npz")
        with pytest.raises(DatasetMismatchError, match="empty"):
            ExpertGraphDataset([tmp_path / "e.npz"])
        with pytest.raises(FileNotFoundError, match="nope.npz"):
            ExpertGraphDataset([tmp_path / "nope.npz"])
