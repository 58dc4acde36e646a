"""Data stage end to end on tiny inputs: real scenes, pybullet lidar, A* labels, splits."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from giwt.config import ConfigError, compose_cfg
from giwt.data.dataset import DatasetMismatchError, dataset_dir, load_split
from giwt.data.generate import (
    generate_scenes,
    generate_shard,
    merge_shards,
    scene_files,
    split_assignment,
    split_of_scenes,
)
from giwt.data.store import GraphStore
from giwt.expert import expert_label
from giwt.world import Scene


@pytest.fixture
def built(cfg, tmp_path):
    """Scenes, two shards and the merged dataset ds4 (Task II) at the tiny profile."""
    cfg.data.scenes, cfg.data.snapshots_per_scene, cfg.data.shards = 5, 2, 2
    scenes = tmp_path / "scenes"
    generate_scenes(cfg, "ds4", scenes)
    shards = [tmp_path / f"shard{k}.npz" for k in range(2)]
    for k, path in enumerate(shards):
        generate_shard(cfg, "ds4", k, scenes, path)
    out = dataset_dir(cfg, "ds4")
    manifest = merge_shards(cfg, "ds4", shards, out)
    return cfg, scenes, shards, out, manifest


class TestExpertShards:
    """Samples follow the sample format and agree with the expert recomputed by hand."""

    def test_format_and_labels(self, built):
        cfg, scenes, shards, _, _ = built
        store = GraphStore.load(shards[0])
        assert len(store) > 0
        files = scene_files(scenes, cfg.data.scenes)
        for g in range(len(store)):
            d = store[g]
            assert d.x.dtype == torch.uint8 and tuple(d.x.shape[1:]) == (2, 101, 101)
            assert int(d.cell[0]) == 24 and d.edge_index.shape[1] == d.num_nodes - 1
            assert (d.edge_index[1] == 0).all() and (d.edge_index[0] > 0).all()
            assert (d.dist < cfg.comm.r_com).all() and (d.bearing.abs() <= np.pi).all()
            assert int(d.y) in (0, 1) and d.x[0, 0].any()  # the deciding robot sees an obstacle
        # recompute one label independently from the saved scene and pose
        g = 0
        scene = Scene.load(files[int(store.meta["scene_index"][g])])
        lab = expert_label(
            scene, store.meta["pos"][g].astype(float), store.meta["goal"][g].astype(float), cfg=cfg
        )
        assert (0 if lab.label > 0 else 1) == int(store.meta["y"][g])
        assert lab.length_m == pytest.approx(float(store.meta["path_length"][g]), rel=1e-5)

    def test_byte_identical_regeneration(self, built, tmp_path):
        """The same config and seed give byte-identical shard files."""
        cfg, scenes, shards, _, _ = built
        again = tmp_path / "again.npz"
        generate_shard(cfg, "ds4", 0, scenes, again)
        assert again.read_bytes() == shards[0].read_bytes()

    def test_bad_shard(self, built, tmp_path):
        """An out-of-range shard is refused before any work, and nothing is written."""
        cfg, scenes, _, _, _ = built
        with pytest.raises(ValueError, match="shard=7"):
            generate_shard(cfg, "ds4", 7, scenes, tmp_path / "x.npz")
        assert not (tmp_path / "x.npz").exists()


class TestSplitsByMap:
    """No map appears in two splits (docs/design.md#splits-by-map); the manifest records counts
    and balance.
    """

    def test_disjoint_maps(self, built):
        cfg, _, _, out, manifest = built
        maps = {
            s: set(GraphStore.load(out / f"{s}.npz").meta["scene_index"].tolist())
            for s in ("train", "test", "val")
        }
        assert not (maps["train"] & maps["test"]) and not (maps["train"] & maps["val"])
        assert not (maps["test"] & maps["val"])
        assert sum(manifest["counts"][s]["maps"] for s in maps) == cfg.data.scenes
        total = manifest["total"]
        assert total["left"] + total["right"] == total["graphs"]
        saved = json.loads((out / "manifest.json").read_text())
        assert saved["seed"] == cfg.data.seed and "seconds" in saved

    def test_split_by_sample(self, built, tmp_path):
        """data.split_by=sample splits the same graphs 3:1:1 by graph: maps are shared
        between splits, and the split is the same every time.
        """
        cfg, _, shards, out, _ = built
        cfg.data.split_by = "sample"
        first = merge_shards(cfg, "ds4", shards, tmp_path / "a")
        again = merge_shards(cfg, "ds4", shards, tmp_path / "b")

        def keys(directory, split):
            meta = GraphStore.load(directory / f"{split}.npz").meta
            return set(zip(meta["scene_index"], meta["snapshot"], meta["robot"], strict=True))

        splits = ("train", "test", "val")
        by_sample = {s: keys(tmp_path / "a", s) for s in splits}
        by_map = {s: keys(out, s) for s in splits}
        assert set().union(*by_sample.values()) == set().union(*by_map.values())
        n = sum(len(v) for v in by_sample.values())
        assert [len(by_sample[s]) for s in splits] == [
            round(n * 3 / 5),
            round(n / 5),
            n - round(n * 3 / 5) - round(n / 5),
        ]
        maps = {s: {k[0] for k in by_sample[s]} for s in splits}
        assert maps["train"] & maps["test"]  # graphs of one map on both sides
        assert [first["counts"][s]["maps"] for s in splits] == [len(maps[s]) for s in splits]
        for s in splits:
            a, b = (
                (tmp_path / "a" / f"{s}.npz").read_bytes(),
                (tmp_path / "b" / f"{s}.npz").read_bytes(),
            )
            assert a == b
        assert again["counts"] == first["counts"]

    def test_split_assignment(self):
        """By map, every graph takes its map's split; an unknown unit is refused by name."""
        scene_index = np.array([0, 0, 1, 2, 2, 2, 3, 4])
        by_map = split_of_scenes(5, [3, 1, 1], 7)
        assert split_assignment(scene_index, 5, [3, 1, 1], 7, "map").tolist() == [
            by_map[i] for i in scene_index
        ]
        assert sorted(split_assignment(scene_index, 5, [3, 1, 1], 7, "sample").tolist()) == sorted(
            ["train"] * 5 + ["test"] * 2 + ["val"] * 1
        )
        with pytest.raises(ValueError, match="data.split_by='day'"):
            split_assignment(scene_index, 5, [3, 1, 1], 7, "day")
        with pytest.raises(ConfigError, match="data.split_by='day'.*map"):
            compose_cfg(["data.split_by=day"])

    def test_load_split(self, built):
        """The PyG dataset loads a split; a mismatched r_fov is refused by name."""
        cfg, _, _, _, _ = built
        cfg.data.datasets = ["ds4"]
        ds = load_split(cfg, "train", {"r_fov": 2.5, "map_size": 101})
        assert len(ds) > 0 and ds[0].x.shape[1:] == (2, 101, 101)
        with pytest.raises(DatasetMismatchError, match="r_fov"):
            load_split(cfg, "train", {"r_fov": 2.0})
        cfg.data.datasets = ["ds1"]
        with pytest.raises(DatasetMismatchError, match="missing"):
            load_split(cfg, "train")
