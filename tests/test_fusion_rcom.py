"""The communication radius apart from the perception radius: tags, stores built at two
radii, the figure's CSV on hand-built runs, and the sweep's place in the workflow.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pandas as pd
import pytest
from conftest import snakemake
from omegaconf import OmegaConf, open_dict

from giwt.config import ConfigError, compose_cfg, data_tag, parse_data_tag
from giwt.data.dataset import dataset_dir
from giwt.data.generate import generate_scenes, generate_shard, store_attrs
from giwt.data.graph import build_graph
from giwt.data.store import GraphStore
from giwt.report.fusion_rcom import COLUMNS, ORACLE, fusion_vs_rcom
from giwt.sensing import comm_neighbours, lidar_from_cfg
from giwt.train.predictions import write_predictions
from giwt.world import Box, Robot, Scene


def at_r_com(cfg, r_com: float):
    """A copy of ``cfg`` with comm.r_com set apart from sensor.r_fov."""
    out = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))
    with open_dict(out):
        out.comm.r_com = float(r_com)
    return out


class TestTagsAndConfig:
    """Data tags, where the data go, and what an r_com apart changes in the config."""

    def test_tags(self):
        """The default r_com keeps the perception tag; another adds it, to the centimetre."""
        assert data_tag(2.5) == data_tag(2.5, 2.5) == "r2.5"
        assert data_tag(2.5, 5.0) == "r2.5c5.0"
        assert data_tag(2.5, 3.75) == "r2.5c3.75"
        assert data_tag(1.5, 5) == "r1.5c5.0"
        for tag, radii in (
            ("r2.5", (2.5, None)),
            ("r2.5c5.0", (2.5, 5.0)),
            ("r3.0c3.75", (3.0, 3.75)),
        ):
            assert parse_data_tag(tag) == radii
        for bad in ("r2.5c", "2.5", "r2.5c5", "r2.5x5.0"):
            with pytest.raises(ValueError, match="not a data tag"):
                parse_data_tag(bad)

    def test_dataset_dir(self, cfg):
        """Training reads the data of its own radii: r2.5 by default, r2.5c5.0 apart."""
        assert dataset_dir(cfg, "ds4").parts[-2:] == ("ds4", "r2.5")
        assert dataset_dir(at_r_com(cfg, 5.0), "ds4").parts[-2:] == ("ds4", "r2.5c5.0")
        assert dataset_dir(at_r_com(cfg, 2.5), "ds4") == dataset_dir(cfg, "ds4")

    def test_r_com_apart_from_r_fov(self):
        """comm.r_com=5 moves the fused canvas and the grid, not the maps or GIWT's beta."""
        base = compose_cfg(["model=giwt"])
        apart = compose_cfg(["model=giwt", "comm.r_com=5.0"])
        assert (apart.sensor.r_fov, apart.comm.r_com, apart.model.r_fov) == (2.5, 5.0, 2.5)
        assert apart.sensor.map_size == base.sensor.map_size == 101
        fused = compose_cfg(["model=cnn_fused", "comm.r_com=5.0"])
        assert (fused.model.r_fov, fused.model.r_com) == (2.5, 5.0)
        assert store_attrs(apart)["r_com"] == 5.0 and store_attrs(apart)["r_fov"] == 2.5

    @pytest.mark.parametrize("value", ["0", "-1.0"])
    def test_r_com_must_be_positive(self, value):
        """r_com <= 0 is refused at composition, naming the field."""
        with pytest.raises(ConfigError, match=r"comm\.r_com"):
            compose_cfg([f"comm.r_com={value}"])

    @pytest.mark.parametrize(
        "override, field",
        [
            ("fusion.rcom.models=[giwt_best]", "fusion.rcom.models"),
            ("fusion.rcom.models=[cnn]", "fusion.rcom.models"),
            ("fusion.rcom.radii=[2.5,2.5]", "fusion.rcom.radii"),
            ("fusion.rcom.radii=[2.5,3.754]", "fusion.rcom.radii"),
            ("fusion.rcom.radii=[0.0]", "fusion.rcom.radii"),
            ("fusion.rcom.pools=[task9]", "fusion.rcom.pools"),
            ("fusion.rcom.max_epochs=0", "fusion.rcom.max_epochs"),
        ],
    )
    def test_sweep_refused(self, override, field):
        """A sweep without its baseline, with radii that share a tag, or no epochs is refused."""
        with pytest.raises(ConfigError, match=re.escape(field)):
            compose_cfg([override])


class TestStoresAtTwoRadii:
    """A store built at r_com = 5 adds the neighbours beyond 2.5 m, and nothing else."""

    def _graph(self, cfg):
        """Robot 0 at (2, 6) facing its goal at (10, 6); teammates at 1, 3.5 and 4.5 m in
        sight, one 4 m away behind a wall and one 7 m away.
        """
        pos = np.array([(2.0, 6.0), (3.0, 6.0), (2.0, 9.5), (6.5, 6.0), (2.0, 2.0), (9.0, 6.0)])
        goal = np.array([10.0, 6.0])
        wall = Box((2.0, 4.0), (1.0, 0.2), 0.0)
        scene = Scene(
            size=(12.0, 12.0), obstacles=[wall], robots=[Robot(p, 0.0, goal) for p in pos]
        )
        poses = np.column_stack([pos, np.zeros(len(pos))])
        scans = lidar_from_cfg(scene, cfg, backend="fast").scan_many(poses)
        geometry = scene.geometry(wall_thickness=float(cfg.world.wall_thickness))
        adj = comm_neighbours(pos, geometry, float(cfg.comm.r_com))
        return build_graph(0, pos, goal, scans, poses[:, 2], adj, cfg)

    def test_hand_built_scene(self, cfg):
        """At 2.5 m only the teammate 1 m ahead; at 5 m also those 3.5 m left and 4.5 m ahead,
        in the cells of the +-5 m grid counted by hand; node 0's map is the same."""
        near, far = self._graph(cfg), self._graph(at_r_com(cfg, 5.0))
        assert near.robot_ids.tolist() == [0, 1]
        assert far.robot_ids.tolist() == [0, 1, 2, 3]  # 4 behind the wall, 5 beyond 5 m
        np.testing.assert_allclose(far.dist.numpy(), [1.0, 3.5, 4.5], atol=1e-6)
        np.testing.assert_allclose(far.bearing.numpy(), [0.0, math.pi / 2, 0.0], atol=1e-6)
        # cells of 10/7 m: (1, 0) -> col 4 row 3; (0, 3.5) -> col 3 row 5; (4.5, 0) -> col 6 row 3
        assert far.cell.tolist() == [24, 25, 38, 27]
        assert near.cell.tolist() == [24, 25]  # 5/7 m cells: (1, 0) -> col 4 row 3
        assert np.array_equal(near.x[:2].numpy(), far.x[:2].numpy())  # maps of nodes 0 and 1

    def test_generated_stores(self, cfg, tmp_path):
        """Shards of the same scenes at 2.5 and 5 m: the same graphs, labels, order and node-0
        maps; every neighbour at 2.5 m is one at 5 m, with the same map, and the others lie
        between 2.5 and 5 m (and some graph has one)."""
        cfg.data.scenes, cfg.data.snapshots_per_scene, cfg.data.shards = 3, 2, 1
        scenes = tmp_path / "scenes"
        generate_scenes(cfg, "ds4", scenes)
        stores = {}
        for r in (2.5, 5.0):
            generate_shard(at_r_com(cfg, r), "ds4", 0, scenes, tmp_path / f"{r}.npz")
            stores[r] = GraphStore.load(tmp_path / f"{r}.npz")
        near, far = stores[2.5], stores[5.0]
        assert (near.attrs["r_com"], far.attrs["r_com"]) == (2.5, 5.0)
        assert near.attrs["r_fov"] == far.attrs["r_fov"] == 2.5
        assert len(near) == len(far) > 0
        for k in near.meta:
            np.testing.assert_array_equal(near.meta[k], far.meta[k], err_msg=k)
        np.testing.assert_array_equal(near.maps[near.node_ptr[:-1]], far.maps[far.node_ptr[:-1]])
        added = 0
        for g in range(len(near)):
            (a0, a1), (b0, b1) = near.node_ptr[g : g + 2], far.node_ptr[g : g + 2]
            ids_a, ids_b = near.robot_ids[a0:a1].tolist(), far.robot_ids[b0:b1].tolist()
            dist_a, dist_b = near.dist[a0 - g : a1 - g - 1], far.dist[b0 - g : b1 - g - 1]
            assert ids_a[0] == ids_b[0] and set(ids_a) <= set(ids_b)
            assert (dist_a < 2.5).all()
            for j, robot in enumerate(ids_b[1:], start=1):
                if robot in ids_a:
                    i = ids_a.index(robot)
                    assert np.array_equal(near.maps[a0 + i], far.maps[b0 + j])
                    assert math.isclose(float(dist_a[i - 1]), float(dist_b[j - 1]), abs_tol=1e-6)
                else:
                    assert 2.5 <= float(dist_b[j - 1]) < 5.0
                    added += 1
        assert added > 0


# ---------------------------------------------------------------- the figure's CSV
#: Two members of pool task2: ds4 holds 3 test graphs, ds5 2 (pooled: graphs 0-4).
MEMBERS = {"ds4": 3, "ds5": 2}
LABELS = np.array([0, 1, 1, 0, 1])
#: Neighbours per pooled graph at each radius (every one at 2.5 m is one at 5 m too).
NEIGHBOURS = {2.5: [0, 1, 0, 2, 0], 5.0: [1, 3, 0, 2, 2]}
#: Correctness per graph: CNN (trained at 2.5 m) and GIWT (best) at each radius, both seeds.
CNN = [1, 0, 1, 0, 1]
GIWT = {2.5: [1, 0, 1, 0, 1], 5.0: [1, 1, 1, 1, 1]}
#: The oracle's own-scan turns (one unreachable) and its turns with neighbours.
OWN = [0, -1, 0, 1, 1]
WITH_NEIGHBOURS = {2.5: OWN, 5.0: [0, 1, 1, 1, 1]}


def _member_slices():
    start = 0
    for name, n in MEMBERS.items():
        yield name, slice(start, start + n)
        start += n


def write_split(path, r_com: float, member: slice) -> str:
    """The test split of one member (its graphs of the pooled order), built at ``r_com``."""
    idx = np.arange(member.start, member.stop)
    n, sizes = len(idx), np.asarray(NEIGHBOURS[r_com])[member] + 1
    nodes = int(sizes.sum())
    store = GraphStore(attrs={"r_fov": 2.5, "r_com": r_com, "map_size": 3, "resolution": 1.0})
    store.maps = np.zeros((nodes, 2, 3, 3), dtype=np.uint8)
    store.cell = np.full(nodes, 24, dtype=np.int8)
    store.robot_ids = np.arange(nodes, dtype=np.int16)
    store.dist = np.ones(nodes - n, dtype=np.float32)
    store.bearing = np.zeros(nodes - n, dtype=np.float32)
    store.node_ptr = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    store.meta = {
        "y": LABELS[member],
        "path_length": np.ones(n, dtype=np.float32),
        "scene_seed": idx // 2,
        "scene_index": idx // 2,
        "snapshot": np.zeros(n, dtype=np.int64),
        "robot": idx,
        "pos": np.zeros((n, 2), dtype=np.float32),
        "goal": np.ones((n, 2), dtype=np.float32),
    }
    store.save(path)
    return str(path)


def write_run(root, model: str, r_com: float, seed: int, correct) -> str:
    """A sweep run on pool task2: metrics.json and its predictions of the pooled split."""
    run = root / "runs" / f"r{r_com}" / model / f"seed{seed}"
    run.mkdir(parents=True)
    correct = np.asarray(correct, dtype=np.uint8)
    write_predictions(
        run / "test_predictions.npz",
        {
            "index": np.arange(len(correct)),
            "label": LABELS,
            "predicted": np.where(correct == 1, LABELS, 1 - LABELS),
            "correct": correct,
            "scene_seed": np.arange(len(correct)) // 2,
        },
    )
    metrics = {"dataset": "task2", "model": model, "seed": seed, "r_com": r_com}
    (run / "metrics.json").write_text(json.dumps({**metrics, "test_acc": float(correct.mean())}))
    return str(run / "metrics.json")


def write_oracle(path, member: slice, r_com: float) -> str:
    """A member's oracle file at ``r_com`` (giwt.report.fusion_oracle.turns_frame's columns)."""
    idx = np.arange(member.start, member.stop)
    neighbours, with_neighbours = NEIGHBOURS[r_com], WITH_NEIGHBOURS[r_com]
    pd.DataFrame(
        {
            "graph": idx - member.start,
            "scene_index": idx // 2,
            "snapshot": 0,
            "robot": idx,
            "task": "II",
            "neighbour_count": np.asarray(neighbours)[member],
            "label": LABELS[member],
            "own": np.asarray(OWN)[member],
            "neighbours": np.asarray(with_neighbours)[member],
            "team": np.asarray(with_neighbours)[member],
        }
    ).to_csv(path, index=False)
    return str(path)


@pytest.fixture
def sweep(tmp_path):
    """Hand-built splits, runs and oracle files of one pool at 2.5 and 5 m, in the order
    the workflow passes them (split keys [pool, r_com, dataset])."""
    keys, tests, oracle = [], [], []
    for r in (2.5, 5.0):
        for name, member in _member_slices():
            keys.append(["task2", r, name])
            tests.append(write_split(tmp_path / f"{name}_{r}.npz", r, member))
            oracle.append(write_oracle(tmp_path / f"{name}_{r}.csv", member, r))
    metrics = [write_run(tmp_path, "cnn", 2.5, s, CNN) for s in (0, 1)]
    metrics += [write_run(tmp_path, "giwt_best", r, s, GIWT[r]) for r in (2.5, 5.0) for s in (0, 1)]
    return {"metrics": metrics, "keys": keys, "tests": tests, "oracle": oracle, "root": tmp_path}


def draw(sweep, **kw):
    """:func:`fusion_vs_rcom` on the sweep fixture; returns the CSV it wrote."""
    root = sweep["root"]
    args = dict(
        metrics_files=sweep["metrics"],
        split_keys=sweep["keys"],
        test_files=sweep["tests"],
        stem=root / "fig" / "fusion_vs_rcom",
        csv_path=root / "fig" / "fusion_vs_rcom.csv",
        formats=["pdf", "png"],
        oracle_files=sweep["oracle"],
        n_boot=200,
        seed=0,
    )
    out = fusion_vs_rcom(**{**args, **kw})
    return out, pd.read_csv(root / "fig" / "fusion_vs_rcom.csv")


class TestFigureCsv:
    """The CSV's numbers, counted by hand, and the checks that the graphs agree."""

    def test_numbers_by_hand(self, sweep):
        """GIWT minus CNN: 0 at 2.5 m (the same outcomes), +0.4 at 5 m (right on graphs 1
        and 3 where CNN is wrong); the oracle: 0 at 2.5 m, at 5 m 4 of 5 against 2 of 5
        (graph 1 unreachable on the own scan, graph 3 wrong)."""
        out, csv = draw(sweep)
        assert list(csv.columns) == list(COLUMNS)
        assert [(r.curve, r.r_com) for r in csv.itertuples()] == [
            ("giwt_best", 2.5),
            ("giwt_best", 5.0),
            (ORACLE, 2.5),
            (ORACLE, 5.0),
        ]
        rows = {(r.curve, r.r_com): r for r in csv.itertuples()}
        at_25, at_5 = rows[("giwt_best", 2.5)], rows[("giwt_best", 5.0)]
        assert (at_25.gain, at_25.ci_lo, at_25.ci_hi) == (0.0, 0.0, 0.0)
        assert math.isclose(at_5.gain, 0.4) and 0.0 <= at_5.ci_lo <= 0.4 <= at_5.ci_hi <= 1.0
        assert (at_5.value, at_5.baseline_value, at_5.seeds, at_5.test_graphs) == (1.0, 0.6, 2, 5)
        assert math.isclose(at_25.mean_neighbours, 0.6) and math.isclose(at_5.mean_neighbours, 1.6)
        o25, o5 = rows[(ORACLE, 2.5)], rows[(ORACLE, 5.0)]
        assert (o25.gain, o25.value, o25.baseline_value) == (0.0, 0.4, 0.4)
        assert math.isclose(o5.gain, 0.4) and o5.ci_lo <= 0.4 <= o5.ci_hi
        assert (o5.value, o5.baseline_value) == (0.8, 0.4)
        assert (o5.unreachable, o5.baseline_unreachable) == (0.0, 0.2)
        assert csv.r_fov.eq(2.5).all() and csv.pool.eq("task2").all()
        assert not at_25.excludes_zero
        r, gain, lo, hi = out["lines"][("task2", "giwt_best")][1]
        assert r == 5.0 and math.isclose(gain, at_5.gain) and math.isclose(hi, at_5.ci_hi)
        *figures, table = out["paths"]
        assert [p.suffix for p in figures] == [".pdf", ".png"] and table.suffix == ".csv"
        assert all(p.stat().st_size > 1000 for p in figures)

    def test_deterministic(self, sweep):
        """The same inputs give the same CSV."""
        _, first = draw(sweep)
        _, second = draw(sweep)
        pd.testing.assert_frame_equal(first, second)

    def test_without_oracle(self, sweep):
        """Without oracle files the CSV holds the models' rows alone."""
        _, csv = draw(sweep, oracle_files=None)
        assert set(csv.curve) == {"giwt_best"}

    def test_cnn_on_other_graphs(self, sweep):
        """A CNN run whose predictions are of other maps is refused, naming its file."""
        bad = sweep["root"] / "runs" / "r2.5" / "cnn" / "seed1" / "test_predictions.npz"
        with np.load(bad) as z:
            preds = {k: z[k] for k in z.files}
        preds["scene_seed"] = preds["scene_seed"] + 7
        write_predictions(bad, preds)
        with pytest.raises(ValueError, match=re.escape(str(bad))):
            draw(sweep)

    def test_split_in_another_order(self, sweep):
        """A split at 5 m whose graphs are in another order is refused, naming the radius."""
        path = sweep["tests"][sweep["keys"].index(["task2", 5.0, "ds4"])]
        store = GraphStore.load(path)
        store.meta["robot"] = store.meta["robot"][::-1].copy()
        store.save(path)
        with pytest.raises(ValueError, match="r_com=5.0.*not the same graphs"):
            draw(sweep)

    def test_store_at_another_radius(self, sweep):
        """A split file read as the 5 m split but built at 2.5 m is refused, naming it."""
        path = sweep["tests"][sweep["keys"].index(["task2", 5.0, "ds5"])]
        store = GraphStore.load(path)
        store.attrs["r_com"] = 2.5
        store.save(path)
        with pytest.raises(ValueError, match=re.escape(path) + ".*r_com=2.5"):
            draw(sweep)

    def test_baseline_at_two_radii(self, sweep):
        """CNN runs at two radii of one pool are refused: it is trained once."""
        extra = [write_run(sweep["root"], "cnn", 5.0, s, CNN) for s in (0, 1)]
        with pytest.raises(ValueError, match="one radius"):
            draw(sweep, metrics_files=[*sweep["metrics"], *extra])


# ---------------------------------------------------------------- the workflow
def _jobs(out) -> dict[str, list[str]]:
    """Rule -> the wildcards line of each of its jobs in a dry run."""
    assert out.returncode == 0, out.stderr[-3000:]
    jobs, rule = {}, None
    for line in out.stdout.splitlines():
        if line.startswith(("rule ", "localrule ", "checkpoint ")):
            rule = line.split()[1].rstrip(":")
            jobs.setdefault(rule, [])
        elif rule and line.strip().startswith("wildcards:"):
            jobs[rule].append(line.strip()[len("wildcards: ") :])
    return jobs


def _outputs(out) -> set[str]:
    """Every output line of a dry run."""
    return {line.strip() for line in out.stdout.splitlines() if line.strip().startswith("output:")}


class TestWorkflow:
    """The sweep is part of `fusion`, not of `all`, whose DAG it leaves as it was."""

    def test_fusion_schedules_the_sweep(self, tiny_dry_run):
        """At tiny (pool task2, radii 2.5 and 5 m): the expert shards and splits of ds4-ds6
        at r2.5c5.0, GIWT (best) and the fused CNN at both radii, CNN at 2.5 m only, the
        oracle at 5 m, and the figure."""
        jobs = _jobs(tiny_dry_run("fusion"))
        for rule in ("expert_shard", "dataset", "oracle_turns"):
            apart = sorted(w.split(",")[0] for w in jobs[rule] if "fov=r2.5c5.0" in w)
            assert apart == ["dataset=ds4", "dataset=ds5", "dataset=ds6"], (rule, jobs[rule])
        assert sorted(jobs["rcom_train"]) == sorted(
            [
                "data=task2, fov=r2.5, model=cnn",
                "data=task2, fov=r2.5, model=giwt_best",
                "data=task2, fov=r2.5, model=cnn_fused",
                "data=task2, fov=r2.5c5.0, model=giwt_best",
                "data=task2, fov=r2.5c5.0, model=cnn_fused",
            ]
        )
        assert "fusion_vs_rcom" in jobs and "fusion" in jobs, sorted(jobs)

    def test_all_is_unchanged(self, tiny_dry_run, tmp_path, repo_env):
        """`all` schedules none of the sweep, no data apart from r_fov, and the same jobs
        whatever the sweep's radii and pools."""
        plain = tiny_dry_run("all")
        moved = snakemake(
            ["-n", "-p", "--config", "profile=tiny"]
            + ["overrides=['fusion.rcom.radii=[3.75,5.0]','fusion.rcom.pools=[task1,task2]']"],
            tmp_path,
            repo_env,
        )
        jobs = _jobs(plain)
        assert "rcom_train" not in jobs and "fusion_vs_rcom" not in jobs, sorted(jobs)
        assert not any(re.search(r"/r[0-9.]+c[0-9]", line) for line in _outputs(plain))
        assert {w for ws in jobs.values() for w in ws} == {
            w for ws in _jobs(moved).values() for w in ws
        }
        assert _outputs(plain) == _outputs(moved)
