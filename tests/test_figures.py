"""Report figures: paper style and saving, every plot on hand-built inputs, and t-SNE."""

from __future__ import annotations

import json

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
import torch
from torch_geometric.data import Data

from giwt.data.store import GraphStore
from giwt.models import build_model, model_cfg
from giwt.report.figures import (
    PALETTE,
    box_corners,
    fov_summary,
    mode_runs,
    plot_fov_sweep,
    plot_ft_hist,
    plot_mode_trace,
    plot_scene_gallery,
    save_figure,
)
from giwt.report.trajectories import plot_trajectories, pose_at
from giwt.report.tsne import (
    embed,
    knn_agreement,
    plot_tsne,
    sample_indices,
    save_features,
    tsne_features,
)
from giwt.train import save_checkpoint
from giwt.world import Box, Cylinder, Robot, Scene

FORMATS = ("pdf", "png")


def _assert_written(paths):
    """Both files exist, are non-empty and carry their format's signature."""
    assert [p.suffix for p in paths] == [".pdf", ".png"]
    pdf, png = (p.read_bytes() for p in paths)
    assert pdf.startswith(b"%PDF") and len(pdf) > 1000
    assert png.startswith(b"\x89PNG") and len(png) > 1000


# --------------------------------------------------------------------------- builders
def _scene(task="I", map_type="C", shift=0.0) -> Scene:
    robots = [
        Robot(np.array([2.0, 10.0 + shift]), 0.0, np.array([18.0, 10.0])),
        Robot(np.array([10.0, 3.0]), 1.57, np.array([10.0, 17.0])),
        Robot(np.array([12.0, 6.0]), 3.14, np.array([4.0, 4.0])),
    ]
    return Scene(
        map_type=map_type,
        task=task,
        seed=7,
        obstacles=[Box((10.0, 10.0), (2.0, 4.0), 0.3), Cylinder((5.0, 15.0), 1.0)],
        robots=robots,
    )


def _line(a, b, ticks):
    """(ticks + 1, 3) poses from a to b in equal steps, yaw along the line."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    s = np.linspace(0.0, 1.0, ticks + 1)[:, None]
    xy = a + s * (b - a)
    yaw = np.full((ticks + 1, 1), np.arctan2(*(b - a)[::-1]))
    return np.hstack([xy, yaw])


def _episode(scene, index, policy, moving, decisions, ticks=50, dt=0.1, modes=None):
    """A trajectory-file entry: robot 0 observed; in Task II every robot moves to its goal."""
    robots = []
    for i, rb in enumerate(scene.robots):
        moves = i == 0 or moving == "all"
        traj = _line(rb.start, rb.goal, ticks) if moves else _line(rb.start, rb.start, ticks)
        robots.append(
            {
                "index": i,
                "moving": moves,
                "reached": moves,
                "unreachable": False,
                "path_length": float(np.linalg.norm(rb.goal - rb.start)) if moves else 0.0,
                "time": ticks * dt,
                "decisions": decisions if i == 0 else [],
                "start": rb.start.tolist(),
                "goal": rb.goal.tolist(),
                "trajectory": traj.tolist(),
                "modes": (modes or "A" * ticks) if moves else "I" * ticks,
            }
        )
    return {
        "scene": index,
        "observed": 0,
        "policy": policy,
        "result": {
            "policy": policy,
            "moving": moving,
            "observed": 0,
            "seed": index,
            "dt": dt,
            "sim_time": ticks * dt,
            "wall_time": 0.0,
            "collisions": 0,
            "collision_events": [],
            "robots": robots,
        },
    }


def _decision(t, pose, choice, neighbours):
    return {
        "time": t,
        "pose": list(pose),
        "choice": choice,
        "expert": choice,
        "neighbours": neighbours,
    }


class TestStyleAndSaving:
    """One style, both formats, deterministic bytes, figures closed."""

    def test_save_both_formats_deterministic(self, tmp_path):
        """Two saves of the same figure give identical PDF and PNG bytes; no temp files."""

        def draw():
            fig, ax = plt.subplots()
            ax.plot([0, 1, 2], [1, 0, 1], color=PALETTE["giwt"])
            return fig

        fig_a, fig_b = draw(), draw()
        a = save_figure(fig_a, tmp_path / "a", FORMATS)
        b = save_figure(fig_b, tmp_path / "b", FORMATS)
        _assert_written(a)
        for pa, pb in zip(a, b, strict=True):
            assert pa.read_bytes() == pb.read_bytes()
        assert sorted(p.name for p in tmp_path.iterdir()) == ["a.pdf", "a.png", "b.pdf", "b.png"]
        # each saved figure is closed (other tests' figures may still be open in this process)
        assert not plt.fignum_exists(fig_a.number) and not plt.fignum_exists(fig_b.number)

    def test_dotted_stem_and_formats_required(self, tmp_path):
        """A dot in the stem is kept; without formats (no config default) it is refused."""
        fig, _ = plt.subplots()
        paths = save_figure(fig, tmp_path / "fov_r2.5", ("pdf", "png"))
        assert [p.name for p in paths] == ["fov_r2.5.pdf", "fov_r2.5.png"]
        fig, _ = plt.subplots()
        with pytest.raises(ValueError, match="report.formats"):
            save_figure(fig, tmp_path / "x")

    def test_palette_covers_every_policy(self):
        """Each policy and model has its own colour."""
        names = ("left", "right", "random", "cnn", "sage", "gat", "giwt", "astar")
        assert set(names) <= set(PALETTE) and len({PALETTE[n] for n in names}) == len(names)

    def test_box_corners(self):
        """A box rotated by 90 degrees swaps its extents."""
        c = box_corners(Box((1.0, 2.0), (4.0, 2.0), np.pi / 2))
        assert np.allclose(c.min(axis=0), [0.0, 0.0]) and np.allclose(c.max(axis=0), [2.0, 4.0])


class TestFovSweep:
    """Accuracy against perception radius: means and sample std over datasets and seeds."""

    def test_values_and_files(self, tmp_path):
        rows = [
            (1.5, "giwt", "ds4", 0, 0.70),
            (1.5, "giwt", "ds4", 1, 0.80),
            (1.5, "giwt", "ds1", 0, 0.90),
            (2.5, "giwt", "ds4", 0, 0.85),
            (1.5, "cnn", "ds4", 0, 0.60),
            (2.5, "cnn", "ds4", 0, 0.65),
        ]
        csv = tmp_path / "fov.csv"
        pd.DataFrame(rows, columns=["r_fov", "model", "dataset", "seed", "test_acc"]).to_csv(
            csv, index=False
        )
        out = plot_fov_sweep(csv, tmp_path / "fov", FORMATS)
        _assert_written(out["paths"])
        (r, mean, std), (r2, mean2, std2) = out["lines"]["giwt"]
        assert r == 1.5 and mean == pytest.approx(0.8) and std == pytest.approx(0.1)
        assert r2 == 2.5 and mean2 == pytest.approx(0.85) and std2 == 0.0  # one run: no bar
        assert list(out["lines"]) == ["cnn", "giwt"]  # Table I order
        assert len(fov_summary(csv)) == 4

    def test_missing_column(self, tmp_path):
        """A CSV without r_fov is refused by name."""
        csv = tmp_path / "bad.csv"
        pd.DataFrame({"model": ["giwt"], "test_acc": [0.5]}).to_csv(csv, index=False)
        with pytest.raises(ValueError, match="r_fov"):
            plot_fov_sweep(csv, tmp_path / "fov", FORMATS)


class TestFtHistogram:
    """FT histograms compare GIWT and always-right on the episodes both solved."""

    def test_paired_means(self, tmp_path):
        rows = []
        for task, fts in (
            ("I", {"giwt": [0.0, 0.1, 0.2, None], "right": [0.3, 0.0, 0.5, 0.1]}),
            ("II", {"giwt": [0.0, 0.05], "right": [0.2, 0.4]}),
        ):
            for p, vals in fts.items():
                for scene, ft in enumerate(vals):
                    rows.append(
                        {
                            "task": task,
                            "policy": p,
                            "scene": scene,
                            "reached": ft is not None,
                            "ft": np.nan if ft is None else ft,
                        }
                    )
        rows.append({"task": "I", "policy": "left", "scene": 0, "reached": True, "ft": 9.0})
        csv = tmp_path / "episodes.csv"
        pd.DataFrame(rows).to_csv(csv, index=False)
        out = plot_ft_hist(csv, tmp_path / "ft", formats=FORMATS)
        _assert_written(out["paths"])
        t1, t2 = out["tasks"]["I"], out["tasks"]["II"]
        assert t1["episodes"] == 3  # scene 3: GIWT did not arrive
        assert t1["giwt"] == pytest.approx(0.1) and t1["right"] == pytest.approx(0.8 / 3)
        assert t2["episodes"] == 2 and t2["right"] == pytest.approx(0.3)


class TestSceneGallery:
    """One map per type with every robot's start and goal."""

    def test_three_types(self, tmp_path):
        files = {}
        for t in "ABC":
            files[t] = tmp_path / f"{t}.json"
            _scene(map_type=t).save(files[t])
        out = plot_scene_gallery(files, tmp_path / "gallery", FORMATS)
        _assert_written(out["paths"])
        assert [p["map_type"] for p in out["panels"]] == ["A", "B", "C"]
        assert all(p["obstacles"] == 2 and p["robots"] == 3 for p in out["panels"])


class TestModeTrace:
    """The mode trace of the observed robot, with its decisions."""

    def test_runs_and_decisions(self, tmp_path):
        scene = _scene()
        modes = "SAABBBBDDFFFFAABBBBG"
        plain = _episode(scene, 0, "giwt", "observed", [], ticks=20, modes="A" * 20)
        busy = _episode(
            scene,
            3,
            "giwt",
            "observed",
            [_decision(0.7, [3.0, 10.0, 0.0], -1, [1])],
            ticks=20,
            modes=modes,
        )
        f = tmp_path / "traj.json"
        f.write_text(json.dumps([plain, busy]))
        out = plot_mode_trace(f, tmp_path / "modes", formats=FORMATS)
        _assert_written(out["paths"])
        assert out["scene"] == 3  # the first episode with a decision
        assert out["decisions"] == [0.7]
        assert [r[0] for r in out["runs"]] == list("SABDFABG")
        assert sum(r[2] for r in out["runs"]) == pytest.approx(2.0)  # 20 ticks of 0.1 s
        assert mode_runs("AAB", 0.5) == [("A", 0.0, 1.0), ("B", 1.0, 0.5)]


class TestTrajectories:
    """Example maps: both policies, decision triangles, neighbours at the decision time."""

    @pytest.fixture
    def files(self, tmp_path):
        dirs, traj = {}, {"right": [], "giwt": []}
        for task, moving in (("I", "observed"), ("II", "all")):
            d = dirs[task] = tmp_path / "scenes" / task
            for k in range(2):
                _scene(task, shift=0.5 * k).save(d / f"scene_{k:05d}.json")
            dec = {
                "right": [_decision(1.0, [5.2, 10.0, 0.0], -1, [1])],
                "giwt": [
                    _decision(1.0, [5.2, 10.0, 0.0], 1, [1, 2]),
                    _decision(2.0, [8.4, 10.0, 0.0], 1, []),
                ],
            }
            for p in traj:
                f = tmp_path / task / p / "shard0_trajectories.json"
                f.parent.mkdir(parents=True)
                # scene 0: no decisions (dull); scene 1: the decisions above
                entries = [
                    _episode(_scene(task), 0, p, moving, []),
                    _episode(_scene(task, shift=0.5), 1, p, moving, dec[p]),
                ]
                f.write_text(json.dumps(entries))
                traj[p].append(f)
        return traj, dirs

    def test_markers_and_neighbours(self, files, tmp_path):
        traj, dirs = files
        out = plot_trajectories(traj, dirs, tmp_path / "traj", formats=FORMATS)
        _assert_written(out["paths"])
        assert [(p["task"], p["scene"]) for p in out["panels"]] == [("I", 1), ("II", 1)]
        assert out["markers"] == {"decision-right": 2, "decision-giwt": 4, "neighbour": 6}
        task1, task2 = (p["policies"] for p in out["panels"])
        assert task1["giwt"]["decision_xy"] == [[5.2, 10.0], [8.4, 10.0]]
        # Task I: teammates stand at their starts
        assert task1["giwt"]["neighbour_xy"] == [[10.0, 3.0], [12.0, 6.0]]
        # Task II: robot 1 moves (10, 3) -> (10, 17) in 50 ticks of 0.1 s; at t = 1 s it
        # is 10/50 of the way, at y = 3 + 14 * 0.2 = 5.8
        (nx, ny), (mx, my) = task2["giwt"]["neighbour_xy"]
        assert (nx, ny) == pytest.approx((10.0, 5.8)) and (mx, my) == pytest.approx((10.4, 5.6))
        assert task2["right"]["neighbour_links"] == 1

    def test_pose_at_clips(self):
        """Times beyond the trajectory give its last pose."""
        robot = {"trajectory": [[0, 0, 0], [1, 0, 0]]}
        assert pose_at(robot, 0.04, 0.1)[0] == 0 and pose_at(robot, 9.0, 0.1)[0] == 1

    def test_wrong_scene_refused(self, files, tmp_path):
        """A scene whose observed robot starts elsewhere is refused."""
        traj, dirs = files
        _scene("I", shift=3.0).save(dirs["I"] / "scene_00001.json")
        with pytest.raises(ValueError, match="does not start"):
            plot_trajectories(traj, {"I": dirs["I"]}, tmp_path / "t", formats=FORMATS)

    def test_no_common_scene(self, files, tmp_path):
        """A policy without trajectories is named."""
        traj, dirs = files
        with pytest.raises(ValueError, match="astar"):
            plot_trajectories(
                traj, dirs, tmp_path / "t", policies=("astar", "giwt"), formats=FORMATS
            )


# --------------------------------------------------------------------------- t-SNE
def _tiny_store(n_graphs, seed=0) -> GraphStore:
    """Star graphs of 1 to 3 nodes with 101 x 101 maps; the label is drawn in the map."""
    rng = np.random.default_rng(seed)
    store = GraphStore(attrs={"r_fov": 2.5, "map_size": 101, "resolution": 0.05, "beams": 360})
    for g in range(n_graphs):
        n = int(rng.integers(1, 4))
        x = (rng.random((n, 2, 101, 101)) < 0.05).astype(np.uint8)
        y = g % 2
        x[0, 0, 40:60, (10 if y == 0 else 80) : (20 if y == 0 else 90)] = 1
        d = Data(
            x=torch.from_numpy(x),
            edge_index=torch.stack([torch.arange(1, n), torch.zeros(n - 1, dtype=torch.long)]),
            dist=torch.from_numpy(rng.uniform(0.3, 2.5, n - 1).astype(np.float32)),
            bearing=torch.from_numpy(rng.uniform(-3, 3, n - 1).astype(np.float32)),
            cell=torch.from_numpy(np.concatenate([[24], rng.integers(0, 49, n - 1)])),
            robot_ids=torch.arange(n),
            num_nodes=n,
        )
        store.append(
            d,
            y=y,
            path_length=1.0,
            scene_seed=g,
            scene_index=g,
            snapshot=0,
            robot=0,
            pos=np.zeros(2),
            goal=np.ones(2),
        )
    return store.finalize()


class TestTsne:
    """Features of a checkpoint on a test split, and the seeded t-SNE panels."""

    @pytest.fixture(scope="class")
    def setup(self, tmp_path_factory):
        tmp = tmp_path_factory.mktemp("tsne")
        torch.manual_seed(0)
        cfg = model_cfg("giwt", encoder_channels=[4, 8, 8], map_size=101)
        save_checkpoint(
            tmp / "giwt.pt", build_model("giwt", encoder_channels=[4, 8, 8], map_size=101), cfg
        )
        _tiny_store(20, seed=1).save(tmp / "a.npz")
        _tiny_store(16, seed=2).save(tmp / "b.npz")
        return tmp

    def test_shapes_labels_and_determinism(self, setup):
        """Four feature sets with one row per drawn graph; the same seed repeats them."""
        files = [setup / "a.npz", setup / "b.npz"]
        f = tsne_features(setup / "giwt.pt", files, n_samples=30, seed=3)
        g = tsne_features(setup / "giwt.pt", files, n_samples=30, seed=3)
        assert f["input"].shape == (30, 2 * 101 * 101)
        assert f["encoder"].shape == (30, 128) and f["graph"].shape == (30, 128)
        assert f["final"].shape == (30, 16) and f["labels"].shape == (30,)
        pooled = np.concatenate([GraphStore.load(p).meta["y"] for p in files])
        assert np.array_equal(f["labels"], pooled[f["indices"]])
        for k in f:
            assert np.array_equal(f[k], g[k]), k
        assert not np.array_equal(
            f["indices"], tsne_features(setup / "giwt.pt", files, n_samples=30, seed=4)["indices"]
        )
        assert len(sample_indices(36, 400, 0)) == 36  # fewer graphs than asked: all

    def test_plot_deterministic(self, setup):
        """The same features and seed give the same embeddings; perplexity is clipped."""
        f = tsne_features(setup / "giwt.pt", [setup / "a.npz"], n_samples=400, seed=0)
        npz = save_features(setup / "features.npz", f)
        a = plot_tsne(npz, setup / "tsne_a", perplexity=30, seed=5, max_iter=250, formats=FORMATS)
        b = plot_tsne(npz, setup / "tsne_b", perplexity=30, seed=5, max_iter=250, formats=FORMATS)
        _assert_written(a["paths"])
        assert a["perplexity"] == 19  # 20 samples
        for k in ("input", "encoder", "graph", "final"):
            assert a["embeddings"][k].shape == (20, 2)
            assert np.array_equal(a["embeddings"][k], b["embeddings"][k])

    def test_separates_a_drawn_label(self, setup):
        """The label is drawn into the input map, so the input embedding separates it."""
        f = tsne_features(setup / "giwt.pt", [setup / "a.npz", setup / "b.npz"], 400, seed=0)
        pts, used = embed(f["input"], perplexity=5, seed=0, max_iter=250)
        assert used == 5 and knn_agreement(pts, f["labels"]) >= 0.9

    def test_knn_and_small_inputs(self):
        """k-NN agreement: 1 for two far pure clusters, 1/2 when one cluster is mixed."""
        pts = np.array([[0, 0], [0, 1], [1, 0], [100, 100], [100, 101], [101, 100]], float)
        assert knn_agreement(pts, np.array([0, 0, 0, 1, 1, 1]), k=2) == 1.0
        # ties count as disagreement: only the first cluster (all 0) agrees
        assert knn_agreement(pts, np.array([0, 0, 0, 1, 1, 0]), k=2) == pytest.approx(0.5)
        with pytest.raises(ValueError, match="at least 3"):
            embed(np.zeros((2, 4)), 30, 0)


# --------------------------------------------------------------------------- registry
class TestFigureRegistry:
    """One registry of figures: plot, inputs, caption and reads, in paper order."""

    def test_entries_resolve(self):
        """Each entry's plot function exists and takes a stem and formats; captions are set."""
        import inspect

        from giwt.report.figure_registry import FIGURES, plot_function

        assert list(FIGURES) == [
            "fov_sweep",
            "tsne",
            "ft_hist",
            "trajectories",
            "mode_trace",
            "scene_gallery",
            "model_input",
        ]
        for name, fig in FIGURES.items():
            params = inspect.signature(plot_function(fig)).parameters
            assert {"stem", "formats"} <= set(params), name
            assert fig.inputs and fig.caption.strip() and "report.formats" in fig.config_reads

    def test_draw_from_registry(self, tmp_path):
        """draw_figure draws a registry figure from its named inputs, in every format."""
        from omegaconf import OmegaConf

        from giwt.report.entry_points import draw_figure

        csv = tmp_path / "fov.csv"
        pd.DataFrame(
            {
                "r_fov": [1.5, 2.5, 1.5, 2.5],
                "model": ["cnn", "cnn", "giwt", "giwt"],
                "test_acc": [0.6, 0.7, 0.65, 0.8],
            }
        ).to_csv(csv, index=False)
        cfg = OmegaConf.create({"report": {"formats": ["pdf", "png"]}})
        out = draw_figure(cfg, "fov_sweep", tmp_path / "f.pdf", {"csv": str(csv)})
        assert [p.name for p in out["paths"]] == ["f.pdf", "f.png"]
        assert out["lines"]["giwt"][1][1] == pytest.approx(0.8)
        with pytest.raises(KeyError, match="csv"):
            draw_figure(cfg, "fov_sweep", tmp_path / "g.pdf", {})
        with pytest.raises(KeyError, match="unknown figure"):
            draw_figure(cfg, "nonsense", tmp_path / "g.pdf", {})
