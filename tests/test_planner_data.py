"""Tests of the planner-key-point datasets and DAgger rounds.

See docs/design.md#planner-key-points and docs/design.md#dagger.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import with_values
from omegaconf import open_dict

from giwt.config import ConfigError, compose_cfg
from giwt.data.generate import generate_scenes, split_of_scenes
from giwt.data.graph import build_graph
from giwt.data.store import GraphStore
from giwt.imitation.dagger import DaggerError, dagger_round
from giwt.imitation.planner_data import (
    EXPLORE_TAG,
    generate_planner_shard,
    merge_planner_shards,
    record_map,
)
from giwt.imitation.recording import ExpertMixTurn, LabelCache, RecordingTurn
from giwt.planner.policies import DecisionContext, ExpertOracle, WorldSnapshot
from giwt.sensing import comm_neighbours, lidar_from_cfg
from giwt.world import Box, Robot, Scene, generate_scene


def explore(mix):
    """make_inner of record_map: the exploration policy with a fixed seed."""
    return lambda oracle, e: ExpertMixTurn(oracle, mix, [7, e])


def state_at(result, scene, tick, cfg):
    """Everyone's poses, scans and communication graph at a tick, rebuilt from the trajectories."""
    poses = np.stack([r.trajectory[tick] for r in result.robots])
    lidar = lidar_from_cfg(scene, cfg)
    try:
        scans = lidar.scan_many(poses)
    finally:
        lidar.close()
    adj = comm_neighbours(
        poses[:, :2],
        scene.geometry(wall_thickness=float(cfg.world.wall_thickness)),
        cfg.comm.r_com,
        cfg.comm.require_los,
    )
    return poses, scans, adj


@pytest.fixture(scope="module")
def task2_episode(cfg_global):
    """One recorded Task II exploration episode (15 robots, 60 s) on a generated map."""
    cfg = with_values(cfg_global, sim__max_time=60.0)
    scene = generate_scene("C", "II", 3, cfg)
    (ep,) = record_map(scene, 1, cfg, (EXPLORE_TAG,), explore(0.5))
    return cfg, scene, ep


class TestRecording:
    """The recorder stores what a live policy sees, and the expert's label at that pose."""

    def test_graphs_are_the_live_state(self, task2_episode):
        """Each graph equals build_graph on the poses of that tick, from the trajectories."""
        cfg, scene, ep = task2_episode
        recs = ep.recorder.records
        assert len(recs) >= 5 and len({r.robot for r in recs}) >= 3
        tick_dt = ep.result.dt
        for r in recs:
            tick = int(round(r.time / tick_dt))
            poses, scans, adj = state_at(ep.result, scene, tick, cfg)
            np.testing.assert_allclose(r.pose, poses[r.robot])
            want = build_graph(r.robot, poses[:, :2], r.goal, scans, poses[:, 2], adj, cfg)
            for key in ("x", "cell", "robot_ids", "dist", "bearing", "edge_index"):
                assert np.array_equal(getattr(r.graph, key).numpy(), getattr(want, key).numpy())
        # teammates were moving: some graphs show a neighbour somewhere else than at its start
        starts = np.array([rb.start for rb in scene.robots])
        moved = [
            np.linalg.norm(
                ep.result.robots[j].trajectory[int(round(r.time / tick_dt)), :2] - starts[j]
            )
            for r in recs
            for j in r.graph.robot_ids[1:].tolist()
        ]
        assert moved and max(moved) > 0.5

    def test_labels_are_the_expert_at_the_pose(self, task2_episode):
        """Labels and lengths equal a fresh oracle's at the recorded pose.

        The episode's own expert labels (run_episode's oracle) agree one for one.
        """
        cfg, scene, ep = task2_episode
        fresh = ExpertOracle(scene, cfg)
        from giwt.expert import expert_label

        for r in ep.recorder.records:
            assert r.label == fresh.label(r.pose[:2], r.goal) != 0
            assert r.path_length == pytest.approx(
                expert_label(scene, r.pose[:2], r.goal, cfg=cfg).length_m
            )
        episode = [
            (rb.index, d) for rb in ep.result.robots for d in rb.decisions if d["expert"] != 0
        ]
        by_robot = sorted(episode, key=lambda t: (t[1]["time"], t[0]))
        recs = sorted(ep.recorder.records, key=lambda r: (round(r.time, 6), r.robot))
        assert len(recs) == len(by_robot)
        for r, (i, d) in zip(recs, by_robot, strict=True):
            assert (r.robot, r.label, r.choice) == (i, d["expert"], d["choice"])
            np.testing.assert_allclose(r.pose, d["pose"])
        counted = sum(ep.recorder.decisions.values())
        assert counted == sum(len(rb.decisions) for rb in ep.result.robots)
        for r in ep.recorder.records:  # order = place among the robot's own decisions
            times = [d["time"] for d in ep.result.robots[r.robot].decisions]
            assert times.index(round(r.time, 6)) == r.order
        assert any(r.order > 0 for r in ep.recorder.records)

    def test_mix_one_executes_the_label(self, cfg_global):
        """expert_mix = 1: every executed turn is the expert's label."""
        cfg = with_values(cfg_global, sim__max_time=60.0)
        scene = generate_scene("A", "II", 11, cfg)
        (ep,) = record_map(scene, 1, cfg, (EXPLORE_TAG,), explore(1.0))
        decisions = [d for rb in ep.result.robots for d in rb.decisions if d["expert"] != 0]
        assert len(decisions) >= 5
        assert all(d["choice"] == d["expert"] for d in decisions)
        assert all(r.choice == r.label for r in ep.recorder.records)

    @pytest.mark.parametrize("mix", [0.0, 0.3, 1.0])
    def test_mix_share(self, mix):
        """The executed share of the expert's turn is mix + (1 - mix) / 2 (a fair coin)."""

        class AlwaysLeft:
            def label(self, xy, goal):
                return 1

        pol = ExpertMixTurn(AlwaysLeft(), mix, 5)
        ctx = DecisionContext(0, 0.0, np.zeros(3), np.ones(8), 0.0, None, goal_xy=np.ones(2))
        turns = pol.decide_many([ctx] * 4000)
        assert np.mean(turns == 1) == pytest.approx(mix + (1 - mix) / 2, abs=0.03)

    def test_unreachable_counted_not_recorded(self, cfg_global):
        """A key point whose goal is walled in is counted but gets no sample."""
        cfg = cfg_global
        box = Box((15.0, 10.0), (3.0, 3.0))
        scene = Scene(
            obstacles=[box], robots=[Robot(np.array([5.0, 10.0]), 0.0, np.array([15.0, 10.0]))]
        )
        oracle = LabelCache(scene, cfg)
        pos = np.array([[5.0, 10.0]])
        scans = lidar_from_cfg(scene, cfg, backend="fast").scan_many(np.array([[5.0, 10.0, 0.0]]))
        world = WorldSnapshot(pos, np.zeros(1), scans, np.zeros((1, 1), bool), pos + [10, 0])
        ctx = DecisionContext(
            0,
            0.0,
            np.array([5.0, 10.0, 0.0]),
            scans[0],
            0.0,
            None,
            goal_xy=np.array([15.0, 10.0]),
            world=world,
        )
        rec = RecordingTurn(ExpertMixTurn(oracle, 1.0, 0), oracle, cfg)
        assert rec.decide_many([ctx]).shape == (1,)
        assert rec.records == [] and rec.decisions == {0: 1}

    def test_bad_mix(self):
        """A mix outside [0, 1] is refused by the policy too."""
        from giwt.planner import PolicyError

        with pytest.raises(PolicyError, match="expert_mix"):
            ExpertMixTurn(None, 1.5, 0)


# --------------------------------------------------------------------------- shards
@pytest.fixture(scope="module")
def planner_ds(cfg_global, tmp_path_factory):
    """A 5-map Task I planner dataset in two shards (short episodes), built once."""
    root = tmp_path_factory.mktemp("planner")
    cfg = with_values(
        cfg_global,
        data__keypoints="planner",
        data__scenes=5,
        data__shards=2,
        data__planner_episodes__I=3,
        sim__max_time=60.0,
        paths__data_dir=str(root / "data"),
    )
    scenes = root / "data" / "scenes" / "ds1"
    generate_scenes(cfg, "ds1", scenes)
    shards = [root / "data" / "planner_shards" / f"shard{k}.npz" for k in range(2)]
    for k, path in enumerate(shards):
        generate_planner_shard(cfg, "ds1", k, scenes, path)
    out = root / "data" / "planner" / "ds1" / "r2.5"
    manifest = merge_planner_shards(cfg, "ds1", shards, out)
    return cfg, scenes, shards, out, manifest


class TestShards:
    """Shards are deterministic, splits stay by map, the manifest tells the decisions."""

    def test_deterministic(self, planner_ds, tmp_path):
        """The same config and seed give a byte-identical shard."""
        cfg, scenes, shards, _, _ = planner_ds
        again = tmp_path / "again.npz"
        generate_planner_shard(cfg, "ds1", 1, scenes, again)
        assert again.read_bytes() == shards[1].read_bytes()

    def test_splits_by_map(self, planner_ds):
        """No map in two splits; every map in the split split_of_scenes gives it."""
        cfg, _, _, out, manifest = planner_ds
        assign = split_of_scenes(5, cfg.data.splits, manifest["split_seed"])
        seen = {}
        for split in ("train", "test", "val"):
            store = GraphStore.load(out / f"{split}.npz")
            maps = set(store.meta["scene_index"].tolist())
            assert all(assign[m] == split for m in maps)
            seen[split] = maps
        assert not (
            seen["train"] & seen["test"]
            or seen["train"] & seen["val"]
            or seen["test"] & seen["val"]
        )
        assert sum(manifest["counts"][s]["graphs"] for s in seen) > 0

    def test_manifest(self, planner_ds):
        """The planner block: the mix, decisions per episode, first/later shares summing to 1."""
        cfg, _, _, out, manifest = planner_ds
        assert json.loads((out / "manifest.json").read_text())["planner"] == manifest["planner"]
        block = manifest["planner"]
        assert block["expert_mix"] == 0.5 and block["episodes_per_map"] == 3
        tot = block["total"]
        assert tot["episodes"] == 15 and tot["labelled"] == manifest["total"]["graphs"]
        assert tot["decisions"] >= tot["labelled"] > 0
        assert tot["first_share"] + tot["later_share"] == pytest.approx(1.0)
        assert tot["decisions_per_episode"] == pytest.approx(tot["decisions"] / 15)
        for split in ("train", "test", "val"):
            assert block["splits"][split].get("labelled", 0) == manifest["counts"][split]["graphs"]
        assert manifest["config"]["data"]["keypoints"] == "planner"

    def test_load_split_reads_planner_data(self, planner_ds):
        """Training with data.keypoints=planner reads the planner directory."""
        from giwt.data.dataset import dataset_dir, load_split

        cfg, _, _, out, manifest = planner_ds
        assert dataset_dir(cfg, "ds1") == out
        assert len(load_split(cfg, "train")) == manifest["counts"]["train"]["graphs"]
        snap = with_values(cfg, data__keypoints="snapshot")
        assert dataset_dir(snap, "ds1").parts[-3] == "datasets"

    def test_needs_planner_mode(self, planner_ds, tmp_path):
        """A planner shard asked with data.keypoints=snapshot is refused."""
        cfg, scenes, _, _, _ = planner_ds
        with pytest.raises(ValueError, match="data.keypoints"):
            generate_planner_shard(
                with_values(cfg, data__keypoints="snapshot"), "ds1", 0, scenes, tmp_path / "x.npz"
            )


# --------------------------------------------------------------------------- DAgger
@pytest.fixture(scope="module")
def cnn_checkpoint(tmp_path_factory):
    """An untrained CNN checkpoint (small encoder)."""
    import torch

    from giwt.models.build import build_model, model_cfg
    from giwt.train.checkpoint import save_checkpoint

    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("ckpt") / "cnn.pt"
    save_checkpoint(
        path,
        build_model("cnn", encoder_channels=[4, 8, 8]),
        model_cfg("cnn", encoder_channels=[4, 8, 8]),
    )
    return path


class TestDagger:
    """A round rolls the model on the training maps only and appends to the train split."""

    def test_round_aggregates(self, planner_ds, cnn_checkpoint, tmp_path):
        """New graphs come from training maps only; test and val are carried over."""
        cfg, scenes, _, base, manifest = planner_ds
        cfg = with_values(cfg, data__dagger_rounds=2)
        out = tmp_path / "round1"
        summary = dagger_round(
            cfg, "ds1", 1, "cnn", cnn_checkpoint, {"ds1": scenes}, base.parents[1], out
        )
        d = out / "ds1" / "r2.5"
        prev = GraphStore.load(base / "train.npz")
        train = GraphStore.load(d / "train.npz")
        new = summary["total"]["labelled"]
        assert new > 0 and len(train) == len(prev) + new
        train_maps = set(
            np.flatnonzero(split_of_scenes(5, cfg.data.splits, manifest["split_seed"]) == "train")
        )
        assert set(train.meta["scene_index"][len(prev) :].tolist()) <= train_maps
        for split in ("test", "val"):
            assert (d / f"{split}.npz").read_bytes() == (base / f"{split}.npz").read_bytes()
        m = json.loads((d / "manifest.json").read_text())
        assert m["dagger"][0]["round"] == 1 and m["dagger"][0]["model"] == "cnn"
        assert m["counts"]["train"]["graphs"] == len(train)
        # the aggregated data is what training reads through data.dagger_dir
        from giwt.data.dataset import load_split

        read = load_split(with_values(cfg, data__dagger_dir=str(out)), "train")
        assert len(read) == len(train)

    def test_round_out_of_range(self, planner_ds, cnn_checkpoint, tmp_path):
        """A round beyond data.dagger_rounds is refused, naming the field."""
        cfg, scenes, _, base, _ = planner_ds
        rounds = int(cfg.data.dagger_rounds)
        with pytest.raises(DaggerError, match=f"data.dagger_rounds={rounds}"):
            dagger_round(
                cfg,
                "ds1",
                rounds + 1,
                "cnn",
                cnn_checkpoint,
                {"ds1": scenes},
                base.parents[1],
                tmp_path / "r",
            )
        with pytest.raises(DaggerError, match="DAgger round 0: must be in"):
            dagger_round(
                cfg,
                "ds1",
                0,
                "cnn",
                cnn_checkpoint,
                {"ds1": scenes},
                base.parents[1],
                tmp_path / "r",
            )

    def test_no_key_point(self, cfg_global, cnn_checkpoint, tmp_path):
        """Open maps give no key point: the round stops naming the round and the model."""
        cfg = with_values(
            cfg_global,
            data__keypoints="planner",
            data__scenes=5,
            data__shards=1,
            data__planner_episodes__I=1,
            data__dagger_rounds=1,
            sim__max_time=30.0,
        )
        scenes = tmp_path / "scenes"
        for k in range(5):
            Scene(
                seed=k,
                robots=[
                    Robot(np.array([2.0, 4.0 + 3 * j]), 0.0, np.array([12.0, 4.0 + 3 * j]))
                    for j in range(3)
                ],
            ).save(scenes / f"scene_{k:05d}.json")
        generate_planner_shard(cfg, "ds1", 0, scenes, tmp_path / "shard0.npz")
        base = tmp_path / "base"
        merge_planner_shards(cfg, "ds1", [tmp_path / "shard0.npz"], base / "ds1" / "r2.5")
        with pytest.raises(DaggerError, match=r"DAgger round 1: the cnn policy .* no key point"):
            dagger_round(
                cfg, "ds1", 1, "cnn", cnn_checkpoint, {"ds1": scenes}, base, tmp_path / "round1"
            )
        assert not (tmp_path / "round1").exists()


# --------------------------------------------------------------------------- config
class TestConfig:
    """Bad planner/DAgger values are refused at config time, naming the field."""

    @pytest.mark.parametrize(
        "overrides, field",
        [
            (["data.dagger_rounds=-1"], "data.dagger_rounds"),
            (["data.keypoints=rollout"], "data.keypoints"),
            (["data.keypoints=planner", "data.expert_mix=1.5"], "data.expert_mix"),
            (["data.keypoints=planner", "data.expert_mix=-0.1"], "data.expert_mix"),
            (["data.planner_episodes.I=0"], "data.planner_episodes.I"),
        ],
    )
    def test_refused(self, overrides, field):
        """compose_cfg refuses the value with a ConfigError naming the field."""
        with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
            compose_cfg(["profile=tiny", *overrides])

    def test_accepted(self):
        """Valid values compose; the mix is not checked when the data are snapshots."""
        cfg = compose_cfg(
            ["profile=tiny", "data.keypoints=planner", "data.expert_mix=1", "data.dagger_rounds=2"]
        )
        assert cfg.data.keypoints == "planner" and cfg.data.dagger_rounds == 2
        assert compose_cfg(["profile=tiny", "data.expert_mix=7"]).data.expert_mix == 7  # unused


class TestChain:
    """The Snakemake chain in Python: train, DAgger round (an MLflow run), train again."""

    @pytest.mark.slow
    def test_train_round_train(self, planner_ds, tmp_path):
        """Each step consumes the previous one's output; the round is one MLflow run."""
        from mlflow import MlflowClient

        from giwt.imitation.dagger import dagger_round_tracked
        from giwt.train.loop import train

        cfg, scenes, _, base, manifest = planner_ds
        assert all(manifest["counts"][s]["graphs"] > 0 for s in ("train", "test", "val"))
        uri = f"sqlite:///{tmp_path}/mlflow.db"
        cfg = with_values(
            cfg,
            data__dagger_rounds=1,
            trainer__max_epochs=1,
            logger__enabled=True,
            logger__tracking_uri=uri,
            paths__mlflow_uri=uri,
        )
        with open_dict(cfg):
            cfg.model = compose_cfg(
                ["profile=tiny", "model=cnn", "model.encoder_channels=[4,8,8]"]
            ).model
        off = with_values(cfg, logger__enabled=False)
        train(off, tmp_path / "r0")
        out = tmp_path / "round1"
        summary = dagger_round_tracked(
            cfg,
            "ds1",
            1,
            "cnn",
            tmp_path / "r0" / "checkpoint.pt",
            {"ds1": scenes},
            base.parents[1],
            out,
        )
        metrics, _ = train(with_values(off, data__dagger_dir=str(out)), tmp_path / "r1")
        assert (tmp_path / "r1" / "checkpoint.pt").exists() and 0 <= metrics["test_acc"] <= 1
        client = MlflowClient(uri)
        exp = client.get_experiment_by_name(cfg.logger.experiments.data)
        (run,) = client.search_runs([exp.experiment_id], "tags.step = 'dagger'")
        assert run.info.run_name == "dagger-ds1-cnn-round1" and run.data.tags["round"] == "1"
        assert run.data.metrics["new_labelled"] == summary["total"]["labelled"] > 0
