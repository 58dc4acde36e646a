"""Tests of the models stage: info gain weight, encoder, the four nets, build_model.

See docs/design.md#models.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf
from torch_geometric.data import Batch, Data

from giwt.bench.train import benchmark_throughput
from giwt.config import BETA_VARIANTS, ConfigError, compose_cfg
from giwt.models import (
    CNNNet,
    GATNet,
    GIWTNet,
    MiniVGG,
    SAGENet,
    build_model,
    build_model_from_cfg,
    info_gain_weight,
    model_cfg,
    random_graph,
    star_graph,
)

MODELS = ["cnn", "sage", "gat", "giwt"]
GNNS = ["sage", "gat", "giwt"]
R_FOV = 2.5  # [m]
SMALL = {"map_size": 21, "encoder_channels": [4, 8, 8], "feature_dim": 32}


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    """One intra-op thread: on a shared 2-core CPU, OpenMP threads on these small tensors
    contend with other processes and run many times slower.
    """
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def small_model(name: str, seed: int = 0, **overrides) -> torch.nn.Module:
    """A model on 21 x 21 maps, in eval mode (BatchNorm uses its running statistics)."""
    torch.manual_seed(seed)
    return build_model(name, **{**SMALL, **overrides}).eval()


def toy_batch(seed: int = 0, sizes=(1, 4, 5, 6)) -> Batch:
    """Star graphs of the given node counts with random maps and neighbour positions."""
    rng = np.random.default_rng(seed)
    return Batch.from_data_list([random_graph(rng, n, SMALL["map_size"], R_FOV) for n in sizes])


def disc_share_outside(r: float, radius: float, n: int = 1500) -> float:
    """Share of disc j (centre (r, 0)) outside disc i (centre 0), both of ``radius``, by
    counting the points of an n x n grid over j's bounding square.
    """
    u = (np.arange(n) + 0.5) / n * 2 * radius - radius
    px, py = np.meshgrid(u + r, u)
    in_j = (px - r) ** 2 + py**2 <= radius**2
    outside_i = px**2 + py**2 > radius**2
    return float((in_j & outside_i).sum() / in_j.sum())


def permute_neighbours(data: Data, perm: list[int], edge_perm: list[int]) -> Data:
    """The same graph with neighbour nodes relabelled by ``perm`` (node 0 stays node 0)
    and the edge list reordered by ``edge_perm``.
    """
    order = torch.tensor([0] + [p + 1 for p in perm])  # new node k = old node order[k]
    new_of_old = torch.empty_like(order)
    new_of_old[order] = torch.arange(len(order))
    ep = torch.tensor(edge_perm, dtype=torch.long)
    return Data(
        x=data.x[order],
        cell=data.cell[order],
        y=data.y,
        edge_index=new_of_old[data.edge_index[:, ep]],
        dist=data.dist[ep],
        bearing=data.bearing[ep],
    )


class TestInfoGainWeight:
    """beta(i, j) against hand values and an exact area count.

    See docs/design.md#information-gain-beta.
    """

    def test_paper_end_points(self):
        """Q = 0 gives 0 and q = 1 gives 1 for the paper's variant."""
        assert info_gain_weight(0.0, R_FOV) == pytest.approx(0.0, abs=1e-12)
        assert info_gain_weight(R_FOV, R_FOV) == pytest.approx(1.0, abs=1e-12)

    def test_paper_half_radius_by_hand(self):
        """Q = 1/2: 1 - 2 (pi/3)/pi + 2 (1/2)(sqrt(3)/2)/pi = 1/3 + sqrt(3)/(2 pi)."""
        by_hand = 1 / 3 + math.sqrt(3) / (2 * math.pi)
        formula = 1 - 2 * math.acos(0.5) / math.pi + 2 * 0.5 * math.sqrt(0.75) / math.pi
        assert by_hand == pytest.approx(formula, abs=1e-15)
        assert info_gain_weight(R_FOV / 2, R_FOV) == pytest.approx(by_hand, abs=1e-12)

    def test_taylor_by_hand(self):
        """4 q / pi - 2 q^3 / (3 pi) at q = 1/2 and q = 1."""
        assert info_gain_weight(R_FOV / 2, R_FOV, "taylor") == pytest.approx(
            2 / math.pi - 1 / (12 * math.pi), abs=1e-12
        )
        assert info_gain_weight(R_FOV, R_FOV, "taylor") == pytest.approx(
            10 / (3 * math.pi), abs=1e-12
        )

    @pytest.mark.parametrize("r", [0.3, 1.0, 1.25, 2.0, 2.5])
    def test_geometric_is_the_disc_share_outside(self, r):
        """Geometric = share of j's sensing disc that i's disc does not cover."""
        assert info_gain_weight(r, R_FOV, "geometric") == pytest.approx(
            disc_share_outside(r, R_FOV), abs=2e-3
        )

    def test_geometric_half_radius_by_formula(self):
        """Geometric at r = R/2 is the formula with q = 1/4."""
        q = 0.25
        want = 1 - 2 * math.acos(q) / math.pi + 2 * q * math.sqrt(1 - q * q) / math.pi
        assert info_gain_weight(R_FOV / 2, R_FOV, "geometric") == pytest.approx(want, abs=1e-12)

    @pytest.mark.parametrize("r", [3.75, 4.5, 5.0])
    def test_beyond_r_fov(self, r):
        """Between r_fov and 2 r_fov (a communication range wider than the view): the
        paper's beta is held at 1, the geometric share is still the disc share outside
        (below 1), and both are 1 from 2 r_fov on, where the discs no longer overlap.
        """
        assert info_gain_weight(r, R_FOV) == pytest.approx(1.0, abs=1e-12)
        geometric = info_gain_weight(r, R_FOV, "geometric")
        assert geometric == pytest.approx(disc_share_outside(r, R_FOV), abs=2e-3)
        if r < 2 * R_FOV:
            assert geometric < 1.0
        else:
            assert geometric == pytest.approx(1.0, abs=1e-12)

    def test_none_is_zero_and_clipping(self):
        """None gives 0; q is clipped to [0, 1] beyond R_FOV."""
        r = np.array([0.0, 1.0, 2.5, 7.0])
        assert np.array_equal(info_gain_weight(r, R_FOV, "none"), np.zeros(4))
        assert info_gain_weight(7.0, R_FOV) == pytest.approx(1.0)

    @pytest.mark.parametrize("variant", BETA_VARIANTS)
    def test_numpy_and_torch_agree_and_keep_type(self, variant):
        """Arrays give arrays, tensors give tensors, with the same values and shape."""
        r = np.array([[0.0, 0.4], [1.25, 2.5]])
        out_np = info_gain_weight(r, R_FOV, variant)
        out_t = info_gain_weight(torch.tensor(r, dtype=torch.float32), R_FOV, variant)
        assert isinstance(out_np, np.ndarray) and out_np.shape == (2, 2)
        assert isinstance(out_t, torch.Tensor) and out_t.dtype == torch.float32
        np.testing.assert_allclose(out_t.numpy(), out_np, atol=1e-6)

    def test_unknown_variant(self):
        """An unknown variant is refused, naming the valid ones."""
        with pytest.raises(ValueError, match="paper, taylor, geometric, none"):
            info_gain_weight(1.0, R_FOV, "exact")


class TestEncoder:
    """The mini VGG: sizes, and the paper's layer order."""

    @pytest.mark.parametrize("map_size, side", [(101, 12), (21, 2), (64, 8)])
    def test_flattened_size(self, map_size, side):
        """Three floor halvings: 101 -> 50 -> 25 -> 12."""
        enc = MiniVGG(2, map_size, [4, 8, 16], 128)
        assert enc.flat_dim == 16 * side * side
        assert enc(torch.zeros(3, 2, map_size, map_size)).shape == (3, 128)

    def test_same_as_paper_order(self):
        """Conv-BN-MaxPool-ReLU equals the paper's Conv-BN-ReLU-MaxPool, train and eval."""
        torch.manual_seed(0)
        enc = MiniVGG(2, 21, [4, 8, 8], 32)
        layers = list(enc.features)
        for k in range(0, len(layers), 7):  # swap MaxPool and ReLU back in each block
            layers[k + 2], layers[k + 3] = layers[k + 3], layers[k + 2]
        paper = torch.nn.Sequential(*layers, torch.nn.Flatten(), enc.fc)
        x = (torch.rand(6, 2, 21, 21) > 0.5).float()
        for mode in (True, False):
            enc.train(mode)
            paper.train(mode)
            torch.testing.assert_close(enc(x), paper(x))

    def test_bad_widths_and_shapes(self):
        """Two widths, a too small map or a wrong input shape are refused."""
        with pytest.raises(ValueError, match="three"):
            MiniVGG(2, 101, [8, 16], 128)
        with pytest.raises(ValueError, match="map_size"):
            MiniVGG(2, 4, [8, 16, 32], 128)
        with pytest.raises(ValueError, match="expected maps"):
            MiniVGG(2, 21, [4, 8, 8], 32)(torch.zeros(1, 2, 20, 20))


class TestBuildModel:
    """build_model composes conf/model/<name>.yaml and instantiates its _target_."""

    @pytest.mark.parametrize(
        "name, cls", [("cnn", CNNNet), ("sage", SAGENet), ("gat", GATNet), ("giwt", GIWTNet)]
    )
    def test_classes_from_target(self, name, cls):
        """Each name builds its class with the paper's sizes (101 maps, F = 128, 16)."""
        model = build_model(name)
        assert type(model) is cls
        assert model.encoder.map_size == 101 and model.encoder.feature_dim == 128
        assert model.mapper.lin1.out_features == 16 and model.mapper.lin2.out_features == 2

    def test_overrides_replace_keys(self):
        """Overrides reach the layers (widths, beta, pos_embedding, heads)."""
        model = build_model("giwt", encoder_channels=[4, 8, 16], beta="none", pos_embedding=False)
        assert model.encoder.channels == [4, 8, 16]
        assert str(model.conv) == (
            "GIWTConv(128, 128, beta='none', pos_embedding=False, self_term='paper')"
        )
        assert build_model("gat", heads=2).conv.heads == 2

    def test_unknown_name(self):
        """An unknown name lists the valid ones."""
        from giwt.registry import model_names

        with pytest.raises(ValueError, match=", ".join(model_names())):
            build_model("transformer")

    def test_unknown_override(self):
        """An override key the config lacks is named."""
        with pytest.raises(ValueError, match="encoder_chanels"):
            build_model("cnn", encoder_chanels=[4, 8, 16])

    def test_from_cfg_dict_and_dictconfig(self):
        """build_model_from_cfg takes the composed config as a dict or a DictConfig."""
        cfg = model_cfg("sage", **SMALL)
        torch.manual_seed(0)
        a = build_model_from_cfg(cfg)
        torch.manual_seed(0)
        b = build_model_from_cfg(OmegaConf.create(cfg))
        assert type(a) is SAGENet
        for (ka, va), (kb, vb) in zip(a.state_dict().items(), b.state_dict().items(), strict=True):
            assert ka == kb and torch.equal(va, vb)

    def test_from_cfg_needs_target(self):
        """A config without _target_ is refused."""
        cfg = model_cfg("giwt")
        del cfg["_target_"]
        with pytest.raises(ValueError, match="_target_"):
            build_model_from_cfg(cfg)


class TestForward:
    """Input and output format of every net."""

    @pytest.mark.parametrize("name", MODELS)
    def test_logits_and_features(self, name):
        """(num_graphs, 2) logits; forward_features has node-0 rows at every stage."""
        model = small_model(name)
        batch = toy_batch()
        assert batch.x.dtype == torch.uint8
        logits = model(batch)
        assert logits.shape == (4, 2)
        feats = model.forward_features(batch)
        assert set(feats) == {"input", "encoder", "graph", "final", "logits"}
        assert feats["input"].shape == (4, 2 * 21 * 21)
        torch.testing.assert_close(feats["input"], batch.x[batch.ptr[:-1]].float().flatten(1))
        assert feats["encoder"].shape == feats["graph"].shape == (4, 32)
        assert feats["final"].shape == (4, 16)
        torch.testing.assert_close(feats["logits"], logits)
        assert model.encode(batch).shape == (batch.num_nodes, 32)

    @pytest.mark.parametrize("name", MODELS)
    def test_single_data_equals_its_batch_row(self, name):
        """A lone Data (no ptr) is one graph; its logits equal its row in a Batch."""
        model = small_model(name)
        batch = toy_batch()
        for g in range(batch.num_graphs):
            torch.testing.assert_close(
                model(batch.get_example(g)), model(batch)[g : g + 1], rtol=1e-5, atol=1e-5
            )

    @pytest.mark.parametrize("name", MODELS)
    def test_forward_encoded_matches_forward(self, name):
        """Logits from shared (pre-encoded) features equal the end-to-end logits."""
        model = small_model(name)
        batch = toy_batch()
        torch.testing.assert_close(
            model.forward_encoded(model.encode(batch), batch), model(batch), rtol=1e-5, atol=1e-5
        )

    @pytest.mark.parametrize("name", MODELS)
    def test_train_step_updates_weights(self, name):
        """One Adam step on the cross-entropy changes the encoder and mapper weights."""
        model = small_model(name).train()
        before = model.encoder.fc.weight.detach().clone()
        opt = torch.optim.Adam(model.parameters(), lr=1e-2)
        batch = toy_batch()
        torch.nn.functional.cross_entropy(model(batch), batch.y).backward()
        opt.step()
        assert not torch.equal(before, model.encoder.fc.weight)

    @pytest.mark.parametrize("name", MODELS)
    def test_training_repeats_with_the_seed(self, name):
        """Two runs of three Adam steps from the same seed end with identical logits."""
        batch = toy_batch()
        outs = []
        for _ in range(2):
            model = small_model(name, seed=3).train()
            opt = torch.optim.Adam(model.parameters(), lr=1e-2)
            for _ in range(3):
                opt.zero_grad()
                torch.nn.functional.cross_entropy(model(batch), batch.y).backward()
                opt.step()
            outs.append(model.eval()(batch))
        assert torch.equal(outs[0], outs[1])


class TestNeighbours:
    """Neighbour order never matters; the CNN ignores neighbours, the GNNs do not."""

    @pytest.mark.parametrize("name", MODELS)
    def test_neighbour_order_invariance(self, name):
        """Relabelling the neighbours and reordering their edges leaves the logits equal."""
        model = small_model(name, beta="paper") if name == "giwt" else small_model(name)
        batch = toy_batch(3, sizes=(4, 5, 6))
        rng = np.random.default_rng(1)
        graphs = batch.to_data_list()
        for g in graphs:
            n_nb = g.num_nodes - 1
            g.dist = g.dist * 0 + torch.linspace(0.3, 2.4, n_nb)  # distinct distances [m]
        shuffled = [
            permute_neighbours(
                g, list(rng.permutation(g.num_nodes - 1)), list(rng.permutation(g.num_edges))
            )
            for g in graphs
        ]
        assert not torch.equal(Batch.from_data_list(shuffled).x, Batch.from_data_list(graphs).x)
        torch.testing.assert_close(
            model(Batch.from_data_list(shuffled)),
            model(Batch.from_data_list(graphs)),
            rtol=1e-5,
            atol=1e-5,
        )

    @pytest.mark.parametrize("train", [False, True])
    def test_cnn_ignores_neighbours(self, train):
        """Adding, removing or altering neighbours leaves the CNN's logits unchanged."""
        model = small_model("cnn").train(train)
        rng = np.random.default_rng(5)
        graphs = [random_graph(rng, 4, 21, R_FOV) for _ in range(3)]
        alone = [star_graph(g.x[:1], [], R_FOV, int(g.y)) for g in graphs]
        altered = [
            star_graph(torch.cat([g.x[:1], 1 - g.x[1:]]), [[0.5, 0.5]] * 3, R_FOV, int(g.y))
            for g in graphs
        ]
        more = [
            star_graph(torch.cat([g.x, g.x[1:]]), [[1.0, -1.0]] * 6, R_FOV, int(g.y))
            for g in graphs
        ]
        want = model(Batch.from_data_list(graphs))
        for variant in (alone, altered, more):
            assert torch.equal(model(Batch.from_data_list(variant)), want)

    @pytest.mark.parametrize("name", GNNS)
    def test_gnns_use_neighbours(self, name):
        """Altering a neighbour's map or removing it changes a GNN's logits."""
        model = small_model(name)
        rng = np.random.default_rng(5)
        g = random_graph(rng, 3, 21, R_FOV)
        altered = g.clone()
        altered.x = torch.cat([g.x[:2], 1 - g.x[2:]])
        alone = star_graph(g.x[:1], [], R_FOV, int(g.y))
        want = model(g)
        assert not torch.allclose(model(altered), want, atol=1e-6)
        assert not torch.allclose(model(alone), want, atol=1e-6)

    @pytest.mark.parametrize("beta", ["paper", "taylor", "geometric"])
    def test_giwt_uses_distance(self, beta):
        """With a beta weight, moving a neighbour (same cell, same map) changes the logits."""
        model = small_model("giwt", beta=beta)
        rng = np.random.default_rng(6)
        g = random_graph(rng, 2, 21, R_FOV)
        near, far = g.clone(), g.clone()
        near.dist, far.dist = torch.tensor([0.4]), torch.tensor([2.2])
        assert not torch.allclose(model(near), model(far), atol=1e-6)
        flat = small_model("giwt", beta="none")
        torch.testing.assert_close(flat(near), flat(far))


class TestPositionInput:
    """GraphSAGE and GAT see a neighbour's cell only with ``position_input=embedding``."""

    @staticmethod
    def _moved(seed: int = 7) -> tuple[Data, Data]:
        """One graph, and the same graph with its neighbours in other cells (same maps and
        distances): only the cell index differs.
        """
        g = random_graph(np.random.default_rng(seed), 3, 21, R_FOV)
        moved = g.clone()
        moved.cell = g.cell.clone()
        moved.cell[1:] = (g.cell[1:] + 10) % 49
        assert not torch.equal(moved.cell, g.cell)
        return g, moved

    @pytest.mark.parametrize("name", ["sage", "gat"])
    def test_published_baselines_ignore_cells(self, name):
        model = small_model(name)
        assert not any("pos_emb" in k for k in model.state_dict())  # as published
        g, moved = self._moved()
        torch.testing.assert_close(model(moved), model(g))

    @pytest.mark.parametrize("name", ["sage", "gat"])
    def test_embedding_reads_cells(self, name):
        model = small_model(name, position_input="embedding")
        g, moved = self._moved()
        features = model.encode(g)  # the same maps: only the cells differ
        fused, fused_moved = model.graph(features, g)[0], model.graph(features, moved)[0]
        assert not torch.allclose(fused_moved, fused, atol=1e-6)
        alone = star_graph(g.x[:1], [], R_FOV, int(g.y))  # no neighbour: the self loop only
        assert model(alone).shape == (1, 2)

    @pytest.mark.parametrize("name", ["sage", "gat"])
    def test_embedding_keeps_order_invariance(self, name):
        model = small_model(name, position_input="embedding")
        g = random_graph(np.random.default_rng(3), 5, 21, R_FOV)
        shuffled = permute_neighbours(g, [3, 1, 0, 2], [2, 0, 3, 1])
        torch.testing.assert_close(model(shuffled), model(g), rtol=1e-5, atol=1e-5)

    def test_bad_value_is_named(self):
        with pytest.raises(ConfigError, match="model.position_input='xyz'.*none, embedding"):
            compose_cfg(["model=gat", "model.position_input=xyz"])


#: The learning test's nets: 16 x 16 maps and narrow widths keep it within seconds.
LEARN = {"map_size": 16, "encoder_channels": [4, 4, 8], "feature_dim": 32}


def rule_dataset(n: int, seed: int) -> list[Data]:
    """The label is visible only through the neighbours: every neighbour's occupied channel
    has its left half (label 0) or right half (label 1) filled; node 0 is pure noise.
    """
    rng = np.random.default_rng(seed)
    size, half = LEARN["map_size"], LEARN["map_size"] // 2
    graphs = []
    for _ in range(n):
        y = int(rng.integers(2))
        nodes = int(rng.integers(2, 5))
        maps = (rng.random((nodes, 2, size, size)) < 0.3).astype(np.uint8)
        cols = slice(0, half) if y == 0 else slice(half, size)
        maps[1:, 0, :, cols] = 1
        radius = R_FOV * np.sqrt(rng.uniform(0.05, 1.0, nodes - 1))  # [m]
        angle = rng.uniform(-np.pi, np.pi, nodes - 1)  # [rad]
        offsets = np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)
        graphs.append(star_graph(maps, offsets, R_FOV, y))
    return graphs


def fit_and_score(name: str, train: list[Data], test: list[Data], epochs: int = 5) -> float:
    """Train with Adam on the cross-entropy; return the held-out accuracy."""
    torch.manual_seed(0)
    model = build_model(name, **LEARN).train()
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    gen = torch.Generator().manual_seed(0)
    for _ in range(epochs):
        order = torch.randperm(len(train), generator=gen).tolist()
        for k in range(0, len(order), 32):
            batch = Batch.from_data_list([train[i] for i in order[k : k + 32]])
            opt.zero_grad()
            torch.nn.functional.cross_entropy(model(batch), batch.y).backward()
            opt.step()
    model.eval()
    batch = Batch.from_data_list(test)
    with torch.no_grad():
        return float((model(batch).argmax(1) == batch.y).float().mean())


class TestLearning:
    """The nets really learn a rule that only the neighbours reveal."""

    @pytest.fixture(scope="class")
    def data(self):
        """300 training and 200 held-out graphs of the neighbour rule."""
        return rule_dataset(300, seed=10), rule_dataset(200, seed=11)

    @pytest.mark.parametrize("name", GNNS)
    def test_gnns_learn_the_neighbour_rule(self, data, name):
        """GIWT, GAT and SAGE exceed 90 % held-out accuracy."""
        assert fit_and_score(name, *data) > 0.9

    def test_cnn_stays_near_chance(self, data):
        """The CNN sees node 0 only, which carries no signal: near 50 %."""
        assert abs(fit_and_score("cnn", *data) - 0.5) < 0.12


class TestBenchmark:
    """benchmark_throughput reports what it measured (no timing is asserted)."""

    def test_report_fields(self):
        """Positive throughput and the settings it ran with."""
        out = benchmark_throughput(
            "giwt",
            n_graphs=8,
            batch_size=4,
            nodes_per_graph=2,
            map_size=21,
            encoder_channels=[4, 8, 8],
        )
        assert out["graphs"] == 8 and out["batch_size"] == 4 and out["nodes_per_graph"] == 2
        assert out["graphs_per_s"] > 0 and out["nodes_per_s"] == pytest.approx(
            2 * out["graphs_per_s"]
        )
        assert out["threads"] == torch.get_num_threads()
        assert out["encoder_channels"] == [4, 8, 8]


class TestDemo:
    """``python -m giwt.models`` runs on its hand-made batch."""

    def test_main_prints_probabilities(self, capsys):
        """Every model gives two probabilities per graph that sum to one."""
        from giwt.models.__main__ import main

        out = main(["--widths", "4", "8", "8"])
        from giwt.registry import snapshot_models

        models = snapshot_models()  # every registered model, the self-term variants included
        assert set(out) == set(models)
        assert len(capsys.readouterr().out.splitlines()) == len(models)
        skipped = {name for name, r in out.items() if "skipped" in r}
        assert skipped <= {"giwt_best"}  # only the val-chosen variant needs a choice file
        if skipped:
            assert "giwt_best.json does not exist" in out["giwt_best"]["skipped"]
        for probs in (r for r in out.values() if "skipped" not in r):
            np.testing.assert_allclose(np.add(probs["p_left"], probs["p_right"]), 1.0, rtol=1e-6)
