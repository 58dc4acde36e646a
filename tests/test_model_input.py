"""The model-input figure (paper Fig. 3b): the decision drawn and the cells it marks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from giwt.config import compose_cfg
from giwt.data.generate import store_attrs
from giwt.data.graph import build_graph
from giwt.data.store import GraphStore
from giwt.report.model_input import cell_origin, composite, plot_model_input, widest_graph
from giwt.sensing import cell_index, comm_neighbours, lidar_from_cfg
from giwt.world import Box, Robot, Scene

#: Neighbours in the deciding robot's goal frame [m] and their cells, counted by hand on
#: the 7 x 7 grid of 5/7 m cells over [-2.5, 2.5]^2 (index = row * 7 + col):
#: (1.0, 0.5): col 4, row 4 -> 32; (-0.7, -1.2): col 2, row 1 -> 9; (0.2, 1.9): col 3, row 6 -> 45.
REL = np.array([(1.0, 0.5), (-0.7, -1.2), (0.2, 1.9)])
HAND_CELLS = [32, 9, 45]


def _graph(cfg, rel: np.ndarray, frame: float):
    """Robot 0 at (5, 5) facing its goal in direction ``frame`` [rad], neighbours at ``rel``."""
    c, s = math.cos(frame), math.sin(frame)
    p0 = np.array([5.0, 5.0])
    pos = np.vstack([p0, p0 + rel @ np.array([[c, s], [-s, c]])])
    goal = p0 + 4.0 * np.array([c, s])
    wall = Box(tuple(p0 + 2.0 * np.array([c, s])), (0.3, 1.0), frame)
    robots = [Robot(p, frame, goal) for p in pos]
    scene = Scene(size=(10.0, 10.0), obstacles=[wall], robots=robots)
    poses = np.column_stack([pos, np.full(len(pos), frame)])
    scans = lidar_from_cfg(scene, cfg, backend="fast").scan_many(poses)
    adj = comm_neighbours(
        pos, scene.geometry(wall_thickness=float(cfg.world.wall_thickness)), float(cfg.comm.r_com)
    )
    return build_graph(0, pos, goal, scans, poses[:, 2], adj, cfg)


def _store(cfg, graphs) -> GraphStore:
    store = GraphStore(attrs=store_attrs(cfg))
    for k, d in enumerate(graphs):
        store.append(
            d,
            y=k % 2,
            path_length=1.0,
            scene_seed=k,
            scene_index=k,
            snapshot=0,
            robot=0,
            pos=np.zeros(2),
            goal=np.ones(2),
        )
    return store.finalize()


class TestModelInput:
    """The figure marks the cells that giwt's cell index gives the neighbours' positions."""

    @pytest.mark.parametrize("frame", [0.0, 2.0])
    def test_cells_positions_and_files(self, cfg, tmp_path, frame):
        """The widest graph is drawn; its marked cells are the hand-counted ones."""
        small = _graph(cfg, REL[:1], frame)
        wide = _graph(cfg, REL, frame)
        also_wide = _graph(cfg, REL[::-1] * 0.5, frame)
        split = tmp_path / "test.npz"
        _store(cfg, [small, wide, also_wide]).save(split)
        out = plot_model_input(split, tmp_path / "fig" / "model_input", formats=["pdf", "png"])
        assert out["graph"] == 1  # the first of the two graphs with four nodes
        assert out["robots"] == [0, 1, 2, 3]
        assert out["cells"] == HAND_CELLS
        assert out["cells"] == cell_index(REL, float(cfg.sensor.r_fov)).tolist()
        np.testing.assert_allclose(out["positions"], REL, atol=1e-5)
        assert out["label"] == "right"  # y = 1 for the graph at index 1
        for path in out["paths"]:
            assert path.exists() and path.stat().st_size > 1000
        assert [p.suffix for p in out["paths"]] == [".pdf", ".png"]

    def test_grid_spans_r_com(self, tmp_path):
        """With comm.r_com = 5 m the 7 x 7 grid spans +-5 m (10/7 m cells), not +-r_fov:
        (3.0, 1.5) is col floor(8 / (10/7)) = 5, row floor(6.5 / (10/7)) = 4 -> cell 33 (on
        the +-2.5 m grid: col clipped to 6, row floor(4 / (5/7)) = 5 -> 41); (-3.0, 3.5) is
        col floor(2 / (10/7)) = 1, row floor(8.5 / (10/7)) = 5 -> 36.
        """
        cfg = compose_cfg(["comm.r_com=5.0"])
        rel = np.array([(3.0, 1.5), (-3.0, 3.5)])
        graph = _graph(cfg, rel, 0.0)
        assert graph.cell.tolist() == [24, 33, 36]
        assert cell_index(np.array([3.0, 1.5]), 2.5) == 41
        split = tmp_path / "test.npz"
        _store(cfg, [graph]).save(split)
        assert GraphStore.load(split).attrs["r_com"] == 5.0
        out = plot_model_input(split, tmp_path / "model_input", formats=["png"])
        assert out["cells"] == [33, 36]

    def test_cell_origin_inverts_cell_index(self):
        """The lower-left corner of every cell lies in that cell, and node 0 is cell 24."""
        r = 2.5
        eps = 1e-6
        for c in range(49):
            x, y = cell_origin(c, r)
            assert cell_index(np.array([x + eps, y + eps]), r) == c
        assert cell_index(np.zeros(2), r) == 24

    def test_composite_codes(self):
        """Occupied beats free; unobserved stays 0."""
        maps = np.zeros((2, 3, 3), dtype=np.uint8)
        maps[1, 0, :] = 1
        maps[0, 0, 0] = 1
        maps[0, 2, 2] = 1
        img = composite(maps)
        assert img.tolist() == [[2, 1, 1], [0, 0, 0], [0, 0, 2]]

    def test_empty_split_refused(self, cfg):
        """A split without graphs is named, not drawn."""
        with pytest.raises(ValueError, match="no graphs"):
            widest_graph(_store(cfg, []))
