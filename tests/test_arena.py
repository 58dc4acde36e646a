"""The Table IV arena: scenes from conf/arena, rollouts of every policy, the table's numbers."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf, open_dict

from giwt.config import ConfigError, check_arena_cfg
from giwt.registry import labels
from giwt.report.arena_table import table4, write_table4
from giwt.sim.arena import (
    arena_scene_seed,
    generate_arena_scenes,
    run_arena,
    run_arena_tracked,
)
from giwt.world import Scene


def _set(cfg, **values):
    """A copy of ``cfg`` with dotted keys (``__`` for dots) replaced."""
    out = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))
    with open_dict(out):
        for key, value in values.items():
            OmegaConf.update(out, key.replace("__", "."), value, merge=False)
    return out


class TestArenaScenes:
    """Arena maps take their world and team from conf/arena and are deterministic."""

    def test_size_robots_and_free_space(self, cfg, tmp_path):
        """Configured size and robot count; starts in a column, goals across, all free."""
        a = cfg.arena.scene
        files = generate_arena_scenes(_set(cfg, arena__maps=3), tmp_path)
        assert [f.name for f in files] == [f"scene_{k:05d}.json" for k in range(3)]
        r_protect = float(cfg.robot.r_protect)
        for k, f in enumerate(files):
            s = Scene.load(f)
            assert s.size == tuple(a.world.size) and s.task == "II"
            assert s.map_type == "ABC"[k] and s.seed == arena_scene_seed(cfg, k)
            assert len(s.robots) == a.robot.count
            assert a.world.min_obstacles <= len(s.obstacles) <= a.world.max_obstacles
            starts = np.array([r.start for r in s.robots])
            goals = np.array([r.goal for r in s.robots])
            np.testing.assert_allclose(starts[:, 0], a.task.column_x)
            np.testing.assert_allclose(goals[:, 0], a.task.goal_x)
            assert (np.diff(starts[:, 1]) > 2 * r_protect).all()
            assert (s.clearance(starts[:, 0], starts[:, 1]) >= r_protect).all()
            assert (s.clearance(goals[:, 0], goals[:, 1]) >= r_protect).all()
            assert ((goals >= 0) & (goals <= np.array(s.size))).all()

    def test_values_come_from_the_config(self, cfg, tmp_path):
        """Another arena size and team in conf give scenes of that size and team."""
        other = _set(
            cfg,
            arena__maps=1,
            arena__scene__world__size=[9.0, 6.0],
            arena__scene__robot__count=3,
            arena__scene__task__goal_x=8.0,
        )
        s = Scene.load(generate_arena_scenes(other, tmp_path)[0])
        assert s.size == (9.0, 6.0) and len(s.robots) == 3
        assert {float(r.goal[0]) for r in s.robots} == {8.0}

    def test_deterministic(self, cfg, tmp_path):
        """The same seed gives byte-identical files; another seed other scenes."""
        small = _set(cfg, arena__maps=2)
        a = generate_arena_scenes(small, tmp_path / "a")
        b = generate_arena_scenes(small, tmp_path / "b")
        assert [f.read_bytes() for f in a] == [f.read_bytes() for f in b]
        c = generate_arena_scenes(_set(small, arena__seed=12345), tmp_path / "c")
        assert [f.read_bytes() for f in a] != [f.read_bytes() for f in c]

    def test_seeds_disjoint_from_data_and_eval(self, cfg):
        """Arena seeds lie above every expert-data seed and every evaluation seed."""
        first = arena_scene_seed(cfg, 0)
        data_max = int(cfg.data.seed) + 1_000_000 * 6 + 999_999  # dataset 6, any map index
        eval_max = int(cfg.eval.seed) + 1_000_000 * 2 + 999_999  # task II, any map index
        assert first > max(data_max, eval_max)

    @pytest.mark.parametrize(
        "key, value, field",
        [
            ("arena__maps", 0, "arena.maps"),
            ("arena__policies", ["left", "sideways"], "arena.policies"),
            ("arena__scene__world__sizee", [8.0, 8.0], "arena.scene.world.sizee"),
            ("arena__scene__task__goal_x", 12.0, "arena.scene.task.goal_x"),
            ("arena__scene__task__column_x", 3.0, "arena.scene.task.column_x"),
            ("arena__scene__robot__count", 40, "arena.scene.robot.count"),
            ("arena__scene__world__min_obstacles", 9, "arena.scene.world.min_obstacles"),
        ],
    )
    def test_bad_config_named(self, cfg, key, value, field):
        """Each bad arena value is refused with its field's name."""
        with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
            check_arena_cfg(_set(cfg, **{key: value}))


def _episode(policy, scene, lengths, reached):
    return {
        "task": "II",
        "policy": policy,
        "scene": scene,
        "map_type": "A",
        "seed": scene,
        "observed": 0,
        "reached": bool(reached[0]),
        "unreachable": False,
        "path_length": lengths[0],
        "time": 1.0,
        "collisions": 0,
        "sim_time": 1.0,
        "decisions": [],
        "moving_reached": list(reached),
        "moving_lengths": list(lengths),
    }


class TestTable4:
    """Per-map APL over arrived robots, the mean over maps and its bootstrap interval."""

    @pytest.fixture
    def episodes(self):
        """Two maps, two policies; one map where no GIWT robot arrived."""
        return pd.DataFrame(
            [
                _episode("left", 7, [10.0, 12.0, 14.0], [True, True, True]),  # APL 12
                _episode("left", 9, [20.0, 9.0, 1.0], [True, False, True]),  # APL 10.5
                _episode("giwt", 7, [8.0, 10.0, 12.0], [True, True, True]),  # APL 10
                _episode("giwt", 9, [5.0, 5.0, 5.0], [False, False, False]),  # none arrived
            ]
        )

    def test_means_and_cells(self, episodes):
        """Maps are numbered in scene order; the average skips a map with no arrival."""
        frame, tex = table4(episodes, ["left", "giwt"], n_boot=200, seed=0, profile="tiny")
        giwt = labels()["giwt"]
        assert list(frame.columns) == ["turn left", giwt]
        assert frame.loc["1", "turn left"] == pytest.approx(12.0)
        assert frame.loc["2", "turn left"] == pytest.approx(10.5)
        assert frame.loc["1", giwt] == pytest.approx(10.0) and np.isnan(frame.loc["2", giwt])
        assert frame.loc["average", "turn left"] == pytest.approx(11.25)
        assert frame.loc["average", giwt] == pytest.approx(10.0)
        assert frame.loc["arrived", "turn left"] == pytest.approx(5 / 6)
        assert frame.loc["arrived", giwt] == pytest.approx(3 / 6)
        lo, hi = frame.loc["ci_lo", "turn left"], frame.loc["ci_hi", "turn left"]
        assert 10.5 <= lo <= 11.25 <= hi <= 12.0
        assert frame.loc["ci_lo", giwt] == frame.loc["ci_hi", giwt] == pytest.approx(10.0)
        assert "\\toprule" in tex and "\\bottomrule" in tex
        assert "\\textbf{10.00}" in tex  # GIWT is best on map 1
        assert "5/6" in tex and "3/6" in tex and "--" in tex

    def test_same_maps_resampled(self):
        """Two policies with equal per-map APLs get equal intervals (same resampled maps)."""
        rows = [
            _episode(p, k, [8.0 + 3 * (k % 4), 9.0], [True, True])
            for p in ("right", "cnn")
            for k in range(8)
        ]
        frame, _ = table4(pd.DataFrame(rows), ["right", "cnn"], n_boot=300, seed=1)
        for key in ("average", "ci_lo", "ci_hi"):
            assert frame.loc[key, "turn right"] == frame.loc[key, "CNN"]
        assert frame.loc["ci_lo", "CNN"] < frame.loc["average", "CNN"] < frame.loc["ci_hi", "CNN"]

    def test_missing_policy_named(self, episodes):
        """A configured policy without episodes is named."""
        with pytest.raises(ValueError, match="cnn"):
            table4(episodes, ["left", "cnn"], n_boot=10, seed=0)


@pytest.fixture(scope="module")
def giwt_checkpoint(tmp_path_factory):
    """An untrained GIWT checkpoint with a small encoder (the project's writer)."""
    import torch

    from giwt.models.build import build_model, model_cfg
    from giwt.train.checkpoint import save_checkpoint

    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("ckpt") / "giwt.pt"
    save_checkpoint(
        path,
        build_model("giwt", encoder_channels=[4, 8, 8]),
        model_cfg("giwt", encoder_channels=[4, 8, 8]),
    )
    return path


class TestArenaRollouts:
    """Every robot of an arena map moves; a model policy runs from a checkpoint."""

    def test_rollouts_to_table(self, cfg, tmp_path, giwt_checkpoint):
        """Left and an untrained GIWT on one map: per-robot records, then Table IV."""
        small = _set(cfg, arena__maps=1, arena__policies=["left", "giwt"])
        scenes = tmp_path / "scenes"
        generate_arena_scenes(small, scenes)
        files = []
        for policy, ckpt in (("left", None), ("giwt", str(giwt_checkpoint))):
            out = tmp_path / f"{policy}.jsonl"
            result = run_arena_tracked(
                small, policy, scenes, out, tmp_path / f"{policy}_traj.json", checkpoint=ckpt
            )
            (e,) = result["episodes"]
            assert len(e["moving_reached"]) == small.arena.scene.robot.count
            assert e["collisions"] == 0 and e["task"] == "II"
            files.append(out)
        frame = write_table4(small, files, tmp_path / "table4_arena.tex")
        assert (tmp_path / "table4_arena.tex").exists() and (tmp_path / "table4_arena.csv").exists()
        read = pd.read_csv(tmp_path / "table4_arena.csv", index_col=0)
        assert [str(i) for i in read.index] == ["1", "average", "ci_lo", "ci_hi", "arrived"]
        assert read.loc["average"].to_numpy() == pytest.approx(frame.loc["average"].to_numpy())

    def test_no_scenes_named(self, cfg, tmp_path):
        """An empty scene directory is named."""
        with pytest.raises(FileNotFoundError, match="arena"):
            run_arena(cfg, "left", tmp_path)
