"""Tests of the early-fusion CNN (``model=cnn_fused``, giwt.models.fused).

See docs/design.md#models: the fusion geometry on hand-built graphs and on graphs the data
stage builds from scans, the combination rule, the CNN on graphs without neighbours,
neighbour order, bad input and the config.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf
from torch_geometric.data import Batch, Data

from giwt.config import ConfigError, compose_cfg
from giwt.models import FusedCNNNet, build_model, build_model_from_cfg, fuse_maps, model_cfg
from giwt.models.fused import NoSharedFeaturesError, canvas_cells, round_half_away
from giwt.models.synthetic_graphs import random_graph, star_graph

S, H, RES, R_FOV = 21, 10, 0.1, 1.0  # node maps of 21 cells at 0.1 m span [-1, 1] m
SMALL = {"map_size": 21, "encoder_channels": [4, 8, 8], "feature_dim": 32}


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    """One intra-op thread (small tensors on a shared 2-core CPU)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def blank(nodes: int, size: int = S) -> np.ndarray:
    """``nodes`` unknown maps (2, size, size)."""
    return np.zeros((nodes, 2, size, size), dtype=np.uint8)


def valid_maps(rng: np.random.Generator, nodes: int, size: int = S) -> np.ndarray:
    """Random maps whose channels are exclusive, as the rasteriser makes them."""
    maps = (rng.random((nodes, 2, size, size)) < 0.3).astype(np.uint8)
    maps[:, 1][maps[:, 0] > 0] = 0
    return maps


def fused(maps, offsets, res=RES, size=None) -> torch.Tensor:
    """The fused canvas (2, S', S') of one star graph."""
    out = fuse_maps(star_graph(maps, offsets, R_FOV, 0), res, size)
    assert out.shape[0] == 1 and out.dtype == torch.uint8
    return out[0]


def cells(channel: torch.Tensor) -> list[tuple[int, int]]:
    """The (row, column) of every set cell of one channel."""
    return [tuple(rc) for rc in torch.nonzero(channel).tolist()]


def fused_model(seed: int = 0, **overrides) -> FusedCNNNet:
    torch.manual_seed(seed)
    return build_model("cnn_fused", **{**SMALL, **overrides}).eval()


class TestGeometry:
    """Columns along +x (toward the goal), rows along +y (to the left), whole-cell shifts."""

    @pytest.mark.parametrize(
        "offset, cell",
        [
            ((1.0, 0.0), (H, H + 10)),  # ahead: +1.0 m / 0.1 m = +10 columns
            ((0.0, 1.0), (H + 10, H)),  # to the left: +10 rows
            ((-1.0, 0.0), (H, H - 10)),  # behind
            ((0.0, -1.0), (H - 10, H)),  # to the right
            ((0.3, -0.2), (H - 2, H + 3)),
        ],
    )
    def test_neighbour_centre_lands_at_its_offset(self, offset, cell):
        """One occupied cell at a neighbour's own centre lands at its offset / res."""
        maps = blank(2)
        maps[1, 0, H, H] = 1
        out = fused(maps, [offset])
        assert cells(out[0]) == [cell] and not out[1].any()

    def test_wider_canvas_spans_r_com(self):
        """r_com = 2 r_fov: 41 cells; the centre at 20, a neighbour 1 m ahead at column 30."""
        size = canvas_cells(S, R_FOV, 2 * R_FOV, RES)
        assert size == 41
        maps = blank(2)
        maps[0, 0, H, H] = 1
        maps[1, 0, H + 1, H] = 1  # one cell to the neighbour's left
        out = fused(maps, [(1.0, 0.0)], size=size)
        assert cells(out[0]) == [(20, 20), (21, 30)]

    def test_cropped_not_wrapped(self):
        """A neighbour's map falling partly off the canvas is cropped at the edge."""
        maps = blank(2)
        maps[1, 0] = 1  # the neighbour's map all occupied
        out = fused(maps, [(1.0, 0.0)])  # its columns 0..10 cover the canvas' 10..20
        assert out[0][:, H:].all() and not out[0][:, :H].any()
        out = fused(maps, [(0.7, -0.4)])
        assert out[0][: S - 4, 7:].all()
        assert not out[0][S - 4 :].any() and not out[0][:, :7].any()
        assert not fused(maps, [(2.5, 0.0)]).any()  # entirely off the canvas
        assert not fused(maps, [(1e30, 0.0)]).any()

    def test_rounding_half_away_from_zero(self):
        """Half cells round away from zero; a half-cell offset ahead moves one column."""
        v = torch.tensor([-2.5, -1.5, -0.5, -0.49, 0.0, 0.49, 0.5, 1.5, 2.5], dtype=torch.float64)
        assert round_half_away(v).tolist() == [-3, -2, -1, -0, 0, 0, 1, 2, 3]
        maps = blank(2, 5)
        maps[1, 0, 2, 2] = 1
        res = 0.25  # 0.125 m is exactly half a cell in binary
        graph = star_graph(maps, [(0.125, 0.0)], R_FOV, 0)
        assert cells(fuse_maps(graph, res)[0, 0]) == [(2, 3)]
        for dx, col in ((-0.15, 1), (-0.1, 2), (0.1, 2), (0.15, 3)):  # +-0.6 and +-0.4 cells
            graph = star_graph(maps, [(dx, 0.0)], R_FOV, 0)
            assert cells(fuse_maps(graph, res)[0, 0]) == [(2, col)], dx

    def test_canvas_cells(self):
        """S + 2 round((r_com - r_fov) / res); r_com = r_fov keeps S."""
        assert canvas_cells(101, 2.5, 2.5, 0.05) == 101
        assert canvas_cells(101, 2.5, 5.0, 0.05) == 201
        assert canvas_cells(101, 2.5, 2.0, 0.05) == 81
        assert canvas_cells(21, 2.5, 2.5, 0.05) == 21  # the tests' small maps
        with pytest.raises(ValueError, match="r_com"):
            canvas_cells(21, 2.5, 1.0, 0.05)
        with pytest.raises(ValueError, match="map_resolution"):
            canvas_cells(21, 2.5, 2.5, 0.0)

    def test_scans_through_the_data_stage(self):
        """From scans via build_graph: a point the neighbour sees lands where it is in the
        deciding robot's goal frame (the goal along world +y, so frame +y is world -x).
        """
        from giwt.data.graph import build_graph

        cfg = OmegaConf.create(
            {
                "sensor": {"r_fov": R_FOV, "map_size": S, "map_resolution": RES},
                "comm": {"r_com": R_FOV},
            }
        )
        positions = np.array([[0.0, 0.0], [0.0, 0.6]])  # robot 1 is 0.6 m toward the goal
        yaws = np.array([0.3, math.pi])
        scans = np.full((2, 4), np.inf)  # beam k at yaw - pi + k pi / 2
        scans[1, 0] = 0.4  # robot 1's beam 0 points along world +x: a hit at (0.4, 0.6)
        adjacency = np.ones((2, 2), dtype=bool)
        graph = build_graph(0, positions, np.array([0.0, 5.0]), scans, yaws, adjacency, cfg)
        out = fuse_maps(graph, RES)[0]
        # the hit in robot 0's goal frame: x = 0.6 (ahead), y = -0.4 (right)
        assert cells(out[0]) == [(H - 4, H + 6)]
        assert out[1, H, H] == 1 and out[1, H - 3, H + 6] == 1  # beams crossed free cells


class TestCombination:
    """Occupied wins over free wins over unknown."""

    def test_occupied_beats_free(self):
        """Both ways round, and free beats unknown."""
        maps = blank(3)
        maps[0, 1, H, H + 2] = 1  # node 0 free where neighbour 1 (2 cells ahead) is occupied
        maps[1, 0, H, H] = 1
        maps[0, 0, H + 1, H] = 1  # node 0 occupied where neighbour 2 (1 cell left) is free
        maps[2, 1, H, H] = 1
        maps[2, 1, H + 5, H] = 1  # free where nobody else saw anything
        out = fused(maps, [(0.2, 0.0), (0.0, 0.1)])
        assert cells(out[0]) == [(H, H + 2), (H + 1, H)]
        assert cells(out[1]) == [(H + 6, H)]

    def test_rule_on_random_maps(self):
        """The rule: occupied = max of occupied, free = max of free where not occupied."""
        rng = np.random.default_rng(0)
        maps = (rng.random((3, 2, S, S)) < 0.4).astype(np.uint8)
        out = fused(maps, [(0.0, 0.0), (0.0, 0.0)]).numpy()  # every neighbour at node 0
        occ = maps[:, 0].max(0)
        np.testing.assert_array_equal(out[0], occ)
        np.testing.assert_array_equal(out[1], maps[:, 1].max(0) * (1 - occ))


class TestModel:
    """The fused CNN is the CNN on the fused map."""

    def test_no_neighbours_is_the_cnn(self):
        """Without neighbours the canvas is node 0's map, and the logits are the CNN's
        with the same weights, also beside graphs that have neighbours.
        """
        rng = np.random.default_rng(1)
        graphs = [star_graph(valid_maps(rng, 1), [], R_FOV, 0) for _ in range(3)]
        graphs.insert(1, star_graph(valid_maps(rng, 3), [(0.5, 0.5), (-1.0, 0.2)], 2.5, 1))
        batch = Batch.from_data_list(graphs)
        cnn = build_model("cnn", **SMALL).eval()
        model = fused_model()
        model.load_state_dict(cnn.state_dict())
        canvas = model.fuse(batch)
        alone = [0, 2, 3]
        assert torch.equal(canvas[alone], batch.x[batch.ptr[:-1]][alone])
        with torch.no_grad():
            torch.testing.assert_close(model(batch)[alone], cnn(batch)[alone])
            torch.testing.assert_close(model(graphs[0]), cnn(graphs[0]))
            assert not torch.allclose(model(batch)[1], cnn(batch)[1])

    def test_forward_features_and_train_step(self):
        """t-SNE features hold the fused map as input; one Adam step changes the weights."""
        rng = np.random.default_rng(2)
        batch = Batch.from_data_list([random_graph(rng, n, S, 2.5) for n in (1, 3, 4)])
        model = fused_model()
        feats = model.forward_features(batch)
        assert set(feats) == {"input", "encoder", "graph", "final", "logits"}
        assert torch.equal(feats["input"], model.fuse(batch).float().flatten(1))
        torch.testing.assert_close(feats["logits"], model(batch))
        model.train()
        before = model.encoder.fc.weight.detach().clone()
        opt = torch.optim.Adam(model.parameters(), lr=1e-2)
        torch.nn.functional.cross_entropy(model(batch), batch.y).backward()
        opt.step()
        assert not torch.equal(before, model.encoder.fc.weight)

    def test_neighbour_order_invariance(self):
        """Relabelling the neighbours and reordering the edges changes nothing."""
        rng = np.random.default_rng(3)
        graphs = [random_graph(rng, n, S, 0.8) for n in (3, 5, 6)]
        shuffled = []
        for g in graphs:
            perm = rng.permutation(g.num_nodes - 1)
            order = torch.tensor([0, *(perm + 1)])  # new node k = old node order[k]
            new_of_old = torch.empty_like(order)
            new_of_old[order] = torch.arange(len(order))
            ep = torch.as_tensor(rng.permutation(g.num_edges))
            shuffled.append(
                Data(
                    x=g.x[order],
                    cell=g.cell[order],
                    y=g.y,
                    edge_index=new_of_old[g.edge_index[:, ep]],
                    dist=g.dist[ep],
                    bearing=g.bearing[ep],
                )
            )
        a, b = Batch.from_data_list(graphs), Batch.from_data_list(shuffled)
        assert not torch.equal(a.x, b.x)
        model = fused_model(r_fov=0.5, r_com=0.5, map_resolution=0.05)
        assert torch.equal(model.fuse(a), model.fuse(b))
        with torch.no_grad():
            assert torch.equal(model(a), model(b))

    def test_shared_features_refused(self):
        """The ROS split (encode, forward_encoded) raises, saying why."""
        model = fused_model()
        graph = random_graph(np.random.default_rng(4), 3, S, 2.5)
        with pytest.raises(NoSharedFeaturesError, match="no per-robot feature"):
            model.encode(graph)
        with pytest.raises(NoSharedFeaturesError, match="model\\(batch\\)"):
            model.forward_encoded(torch.zeros(3, 32), graph)


class TestBadInput:
    def graph(self) -> Data:
        return star_graph(blank(3), [(0.5, 0.0), (0.0, 0.5)], R_FOV, 0)

    @pytest.mark.parametrize("key", ["dist", "bearing"])
    def test_missing_offsets(self, key):
        """Neighbours without dist or bearing are refused by name."""
        g = self.graph()
        del g[key]
        with pytest.raises(ValueError, match=f"no {key}"):
            fuse_maps(g, RES)
        alone = star_graph(blank(1), [], R_FOV, 0)
        del alone.dist, alone.bearing
        assert torch.equal(fuse_maps(alone, RES)[0], alone.x[0])  # no neighbour, no need

    def test_not_a_star(self):
        """An edge into a neighbour, a neighbour without edge, a NaN offset are refused."""
        g = self.graph()
        g.edge_index = torch.tensor([[1, 0], [0, 2]])
        with pytest.raises(ValueError, match="star graphs"):
            fuse_maps(g, RES)
        g = self.graph()
        g.edge_index, g.dist, g.bearing = g.edge_index[:, :1], g.dist[:1], g.bearing[:1]
        with pytest.raises(ValueError, match="star graphs"):
            fuse_maps(g, RES)
        g = self.graph()
        g.dist = torch.tensor([float("nan"), 0.5])
        with pytest.raises(ValueError, match="finite"):
            fuse_maps(g, RES)
        g = self.graph()
        g.dist = g.dist[:1]
        with pytest.raises(ValueError, match="one value per edge"):
            fuse_maps(g, RES)

    def test_wrong_maps(self):
        """Maps of another size than the model's, or of three channels, are refused."""
        with pytest.raises(ValueError, match="21 cells"):
            fused_model()(star_graph(blank(1, 23), [], R_FOV, 0))
        with pytest.raises(ValueError, match="occupied/free"):
            fuse_maps(Data(x=torch.zeros(1, 3, S, S), edge_index=torch.zeros(2, 0)), RES)


class TestConfig:
    def test_build_from_the_config(self):
        """model=cnn_fused builds the fused CNN with the sensor's geometry."""
        model = build_model("cnn_fused")
        assert type(model) is FusedCNNNet
        assert (model.node_map_size, model.canvas_size, model.encoder.map_size) == (101, 101, 101)
        assert (model.r_fov, model.r_com, model.map_resolution) == (2.5, 2.5, 0.05)
        cfg = compose_cfg(["model=cnn_fused", "comm.r_com=5.0"])
        assert cfg.model.r_com == 5.0
        assert build_model_from_cfg(cfg.model).encoder.map_size == 201

    def test_registry_row(self):
        from giwt.registry import model_labels, policy

        assert model_labels()["cnn_fused"] == "CNN (early fusion)"
        assert policy("cnn_fused").model == "cnn_fused"

    def test_unknown_key_refused(self):
        """A key the fused CNN does not take is refused at compose and at build time."""
        with pytest.raises(ConfigError, match=r"model\.beta"):
            compose_cfg(["model=cnn_fused", "model.beta=none"])
        with pytest.raises(ValueError, match="beta"):
            build_model("cnn_fused", beta="none")
        cfg = compose_cfg(["model=cnn_fused", "+model.beta=none"])
        with pytest.raises(ValueError, match=r"model\.beta"):
            build_model_from_cfg(cfg.model)
        assert "r_com" in model_cfg("cnn_fused")


def test_ros_refuses_a_fused_checkpoint(tmp_path):
    """The ROS nodes share encoded features: a cnn_fused checkpoint is refused when loaded,
    naming the model, instead of failing at the first team message.
    """
    from giwt.planner.policies import PolicyError
    from giwt.ros.features import SharedFeatureModel
    from giwt.train import save_checkpoint

    cfg = compose_cfg(["model=cnn_fused", "model.encoder_channels=[4,4,8]", "model.feature_dim=16"])
    mc = OmegaConf.to_container(cfg.model, resolve=True)
    path = tmp_path / "fused.pt"
    save_checkpoint(path, build_model_from_cfg(mc), mc, {"note": "random weights"})
    with pytest.raises(PolicyError, match="'cnn_fused', which fuses the team's maps"):
        SharedFeatureModel(path, cfg)
