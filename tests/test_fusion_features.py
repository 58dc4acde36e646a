"""Features and attention: the k-NN separability of the t-SNE features, GIWT's weight
alpha + beta by neighbour cell, and their jobs.

See docs/design.md#features-and-attention.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import torch
from conftest import job_counts
from omegaconf import OmegaConf
from torch_geometric.data import Batch, Data

from giwt.data.store import GraphStore
from giwt.models import GIWTConv
from giwt.report.attention import (
    attention_by_cell,
    edge_weights,
    giwt_attention,
    graph_attention,
    plot_attention,
    split_attention,
)
from giwt.report.tsne import STAGES
from giwt.report.tsne_knn import knn_correct, knn_table
from giwt.sensing import cell_index

R_FOV = 2.5  # [m]
SIZE = 21  # map cells a side
SELF_TERMS = ["paper", "skip", "root"]


def clusters(n: int = 6, gap: float = 100.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Two tight clusters of n points each, ``gap`` apart, labels 0 then 1."""
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(2 * n, 3))
    pts[n:] += gap
    return pts, np.repeat([0, 1], n)


def crossed(n: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """2n points whose n nearest others are all of the other label.

    A_i = e_i and B_j = (e_0 + ... + e_{n-1}) / n + e_{n+j}: for n = 6 two points of one label
    are sqrt(2) apart, an A and a B sqrt(11/6).
    """
    a = np.eye(2 * n)[:n]
    b = np.ones(n) / n
    bs = np.hstack([np.tile(b, (n, 1)), np.eye(n)])
    return np.vstack([a, bs]), np.repeat([0, 1], n)


class TestKnn:
    """The leave-one-out vote on hand-built points where its answer is known."""

    def test_separated_clusters(self):
        """Two far-apart clusters: every point's 5 nearest share its label."""
        pts, labels = clusters()
        assert knn_correct(pts, labels, 5).all()

    def test_nearest_all_of_the_other_label(self):
        """Every point's 5 nearest others carry the other label: accuracy 0."""
        pts, labels = crossed()
        d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
        np.fill_diagonal(d, np.inf)
        other = labels[:, None] != labels[None]
        assert np.where(other, d, 0).max(axis=1).max() < np.where(other, np.inf, d).min()
        assert not knn_correct(pts, labels, 5).any()

    def test_leave_one_out(self):
        """A point is never its own neighbour: with k = 1 each point's nearest other is of
        the other label, so all miss (counting itself, all would be right)."""
        pts = np.array([[0.0], [1.0], [10.0], [11.0]])
        labels = np.array([0, 1, 0, 1])
        assert not knn_correct(pts, labels, 1).any()

    def test_ties(self):
        """A tied vote is a miss; equal distances are taken in index order."""
        pts = np.array([[0.0], [-1.0], [1.0], [50.0], [51.0]])
        assert not knn_correct(pts, np.array([0, 0, 1, 1, 1]), 2)[0]  # one vote each
        assert not knn_correct(pts, np.array([0, 1, 0, 1, 1]), 1)[0]  # index 1 first: 1
        assert knn_correct(pts, np.array([0, 0, 1, 1, 1]), 1)[0]  # index 1 first: 0

    @pytest.mark.parametrize("k", [0, 12])
    def test_bad_k(self, k):
        """The vote needs 1 <= k < n: at least one point left out of it."""
        pts, labels = clusters()
        with pytest.raises(ValueError, match="k="):
            knn_correct(pts, labels, k)

    def test_table(self):
        """Every depth gets its accuracy with an interval around it; a depth equal to the
        input differs from it by exactly 0; the table repeats."""
        pts, labels = clusters()
        mixed = np.random.default_rng(1).normal(size=pts.shape)
        feats = {s: pts for s in STAGES}
        feats.update(final=mixed, labels=labels)
        frame = knn_table(feats, 5, n_boot=200, seed=3)
        assert list(frame.stage) == list(STAGES)
        assert (frame.acc_lo <= frame.acc).all() and (frame.acc <= frame.acc_hi).all()
        assert frame.set_index("stage").acc["input"] == 1.0
        row = frame.set_index("stage").loc["encoder"]
        assert (row.diff_input, row.diff_input_lo, row.diff_input_hi) == (0.0, 0.0, 0.0)
        assert np.isnan(frame.set_index("stage").diff_input["input"])
        final = frame.set_index("stage").loc["final"]
        assert final.diff_input_lo <= final.diff_input <= final.diff_input_hi
        pd.testing.assert_frame_equal(frame, knn_table(feats, 5, n_boot=200, seed=3))


def beta_paper(r: float) -> float:
    """The paper's information gain weight of a neighbour at r [m]."""
    q = min(r / R_FOV, 1.0)
    return 1 - 2 * math.acos(q) / math.pi + 2 * q * math.sqrt(1 - q * q) / math.pi


def hand_conv(self_term: str, beta: str = "paper") -> GIWTConv:
    """A GIWTConv with known weights: W = I, PE(c) = (c / 100, 0), a_src = (1, 0), a_dst =
    (0, 1), learned beta scale 0.5."""
    conv = GIWTConv(2, 2, r_fov=R_FOV, beta=beta, self_term=self_term)
    with torch.no_grad():
        conv.lin.weight.copy_(torch.eye(2))
        conv.pos_emb.weight.zero_()
        conv.pos_emb.weight[:, 0] = torch.arange(49) / 100
        conv.att_src.copy_(torch.tensor([[1.0, 0.0]]))
        conv.att_dst.copy_(torch.tensor([[0.0, 1.0]]))
        if conv.beta_scale is not None:
            conv.beta_scale.fill_(0.5)
    return conv.eval()


def hand_weights(x, cells, dist, scale: float = 1.0) -> np.ndarray:
    """alpha(0, j) + beta(0, j) of a star graph (node 0 first) by hand, for hand_conv."""
    pf = [(x[i][0] + cells[i] / 100, x[i][1]) for i in range(len(x))]
    score = [pf[j][0] + pf[0][1] for j in range(len(x))]  # a_src . PF(j) + a_dst . PF(0)
    score = [s if s > 0 else 0.2 * s for s in score]
    total = sum(math.exp(s) for s in score)  # over {0} + N(0)
    return np.array(
        [math.exp(score[j]) / total + scale * beta_paper(dist[j - 1]) for j in range(1, len(x))]
    )


class PassThrough(torch.nn.Module):
    """A GIWT model whose encoder passes the node features through."""

    def __init__(self, conv: GIWTConv) -> None:
        super().__init__()
        self.conv = conv

    def encode(self, batch) -> torch.Tensor:
        """The node features, as floats."""
        return batch.x.float()


STAR_X = [[[0.3, -0.2], [1.0, 0.5], [-0.4, 0.9], [0.1, 0.1]], [[-0.5, 0.2], [0.7, -0.3]]]
STAR_CELLS = [[24, 3, 40, 25], [24, 10]]
STAR_DIST = [[1.0, 2.0, 3.0], [0.5]]  # [m]; 3.0 lies beyond r_fov: beta = 1


def star_batch() -> Batch:
    """Two hand-built star graphs (3 and 1 neighbours, edges j -> 0) in one batch."""
    graphs = []
    for x, cells, dist in zip(STAR_X, STAR_CELLS, STAR_DIST, strict=True):
        n = len(x)
        graphs.append(
            Data(
                x=torch.tensor(x),
                edge_index=torch.stack([torch.arange(1, n), torch.zeros(n - 1, dtype=torch.long)]),
                cell=torch.tensor(cells),
                dist=torch.tensor(dist),
                num_nodes=n,
            )
        )
    return Batch.from_data_list(graphs)


class TestEdgeWeights:
    """alpha + beta of a hand-built layer on hand-built star graphs, against the hand
    computation."""

    @pytest.mark.parametrize("self_term", SELF_TERMS)
    @pytest.mark.parametrize("beta", ["paper", "learned"])
    def test_star_by_hand(self, self_term, beta):
        """Every edge's weight equals the hand value, keyed by its neighbour's cell."""
        conv = hand_conv(self_term, beta)
        scale = 0.5 if beta == "learned" else 1.0
        with torch.no_grad():
            got = graph_attention(PassThrough(conv), star_batch())
        want = np.concatenate(
            [hand_weights(*g, scale) for g in zip(STAR_X, STAR_CELLS, STAR_DIST, strict=True)]
        )
        np.testing.assert_allclose(got["alpha"] + got["beta"], want, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(
            got["beta"], [scale * beta_paper(r) for d in STAR_DIST for r in d], rtol=1e-6
        )
        assert got["cell"].tolist() == [3, 40, 25, 10]

    def test_self_loop_refused(self):
        """The layer adds its own self loops; a given one is refused."""
        x = torch.zeros(2, 2)
        with pytest.raises(ValueError, match="self loop"):
            edge_weights(hand_conv("paper"), x, torch.tensor([[1, 0], [0, 0]]), None, None)


def tiny_store(counts=(2, 0, 3, 1, 4), seed=0) -> GraphStore:
    """Star graphs with ``counts`` neighbours, random maps, positions within r_fov."""
    rng = np.random.default_rng(seed)
    counts = np.asarray(counts)
    ptr = np.concatenate([[0], np.cumsum(counts + 1)]).astype(np.int64)
    n, nodes = len(counts), int(ptr[-1])
    dist = rng.uniform(0.3, R_FOV, nodes - n).astype(np.float32)
    bearing = rng.uniform(-np.pi, np.pi, nodes - n).astype(np.float32)
    cell = np.full(nodes, 24, dtype=np.int8)
    roots = np.zeros(nodes, dtype=bool)
    roots[ptr[:-1]] = True
    xy = np.stack([dist * np.cos(bearing), dist * np.sin(bearing)], axis=1)
    cell[~roots] = cell_index(xy, R_FOV)
    meta = {
        "y": rng.integers(0, 2, n),
        "path_length": np.ones(n, dtype=np.float32),
        "scene_seed": np.arange(n),
        "scene_index": np.arange(n),
        "snapshot": np.zeros(n, dtype=np.int64),
        "robot": np.zeros(n, dtype=np.int64),
        "pos": np.zeros((n, 2), dtype=np.float32),
        "goal": np.ones((n, 2), dtype=np.float32),
    }
    attrs = {"r_fov": R_FOV, "r_com": R_FOV, "map_size": SIZE, "resolution": 0.25, "beams": 8}
    maps = (rng.random((nodes, 2, SIZE, SIZE)) < 0.3).astype(np.uint8)
    robot_ids = np.arange(nodes, dtype=np.int16)
    return GraphStore(attrs, maps, cell, robot_ids, dist, bearing, ptr, meta)


def tiny_giwt(name: str = "giwt", seed: int = 0, **options):
    """A small GIWT (or other) model built from its config, and that config."""
    from giwt.models.build import build_model_from_cfg, model_cfg

    cfg = model_cfg(name, map_size=SIZE, encoder_channels=[2, 2, 2], feature_dim=8, **options)
    torch.manual_seed(seed)
    return build_model_from_cfg(cfg).eval(), cfg


def graph_by_hand(model, data: Data) -> np.ndarray:
    """alpha(0, j) + beta(0, j) of one graph from the layer's weights, with numpy."""
    conv = model.conv

    def weight(p):
        return p.detach().double().numpy()

    with torch.no_grad():
        f = model.encode(Batch.from_data_list([data])).double().numpy()
    pf = f @ weight(conv.lin.weight).T + weight(conv.pos_emb.weight)[data.cell.numpy()]
    a_src, a_dst = weight(conv.att_src)[0], weight(conv.att_dst)[0]
    score = pf @ a_src + pf[0] @ a_dst  # j in {0} + N(0), node 0 first
    score = np.where(score > 0, score, conv.negative_slope * score)
    alpha = np.exp(score) / np.exp(score).sum()
    return alpha[1:] + np.array([beta_paper(float(r)) for r in data.dist])


class TestSplitAttention:
    """A whole split through a built GIWT model, batch by batch."""

    def test_matches_graph_by_graph(self):
        """Batched weights equal the per-graph hand computation, keyed by the store's
        neighbour cells, and the pass repeats exactly."""
        store = tiny_store()
        model, _ = tiny_giwt()
        got = split_attention(model, store, batch_size=2)
        want = np.concatenate([graph_by_hand(model, store[g]) for g in range(len(store))])
        np.testing.assert_allclose(got["alpha"] + got["beta"], want, rtol=1e-5, atol=1e-6)
        roots = np.zeros(len(store.cell), dtype=bool)
        roots[store.node_ptr[:-1]] = True
        assert got["cell"].tolist() == store.cell[~roots].astype(int).tolist()
        again = split_attention(model, store, batch_size=2)
        assert all(np.array_equal(got[k], again[k]) for k in got)


def record(model, task, dataset, seed, cells, alpha, beta):
    """One run's weights as :func:`split_attention` gives them."""
    return {
        "model": model,
        "task": task,
        "dataset": dataset,
        "seed": seed,
        "cell": np.asarray(cells),
        "alpha": np.asarray(alpha, dtype=float),
        "beta": np.asarray(beta, dtype=float),
    }


class TestByCell:
    """The means and counts per (model, task, cell)."""

    def test_means_and_counts(self):
        """Means pool every (seed, edge); edges count once; empty cells get no row."""
        recs = [
            record("giwt", "I", "ds1", 0, [3, 3, 10], [0.1, 0.3, 0.5], [0.0, 0.2, 1.0]),
            record("giwt", "I", "ds1", 1, [3, 3, 10], [0.2, 0.2, 0.1], [0.0, 0.2, 1.0]),
            record("giwt", "I", "ds2", 0, [10], [0.6], [0.5]),
            record("giwt", "II", "ds4", 0, [48], [0.4], [0.25]),
        ]
        frame = attention_by_cell(recs).set_index(["task", "cell"])
        assert sorted(frame.index) == [("I", 3), ("I", 10), ("II", 48)]
        assert frame.loc[("I", 3), "edges"] == 2 and frame.loc[("I", 10), "edges"] == 2
        assert frame.loc[("I", 3), "weight"] == pytest.approx((0.1 + 0.5 + 0.2 + 0.4) / 4)
        assert frame.loc[("I", 10), "alpha"] == pytest.approx((0.5 + 0.1 + 0.6) / 3)
        assert frame.loc[("I", 10), "beta"] == pytest.approx(2.5 / 3)
        assert (frame.loc[("I", 3), "row"], frame.loc[("I", 3), "col"]) == (0, 3)
        assert frame.loc[("I", 10), ["datasets", "seeds"]].tolist() == [2, 2]

    def test_seeds_must_agree(self):
        """Two seeds of one dataset with other edges are refused."""
        recs = [record("giwt", "I", "ds1", s, c, [0.1], [0.0]) for s, c in ((0, [3]), (1, [4]))]
        with pytest.raises(ValueError, match="differ"):
            attention_by_cell(recs)

    def test_plot(self, tmp_path):
        """The heat map holds each cell's mean at (row, col), blank elsewhere."""
        recs = [record("giwt", "I", "ds1", 0, [3, 30], [0.2, 0.4], [0.1, 0.1])]
        frame = attention_by_cell(recs)
        out = plot_attention(frame, tmp_path / "att", ["png"])
        grid = out["grids"][("giwt", "I")]
        assert grid[0, 3] == pytest.approx(0.3) and grid[4, 2] == pytest.approx(0.5)
        assert np.isnan(grid).sum() == 47 and out["paths"][0].is_file()


class TestEntry:
    """The entry point on saved runs: GIWT runs kept, the others skipped."""

    def test_giwt_runs_only(self, tmp_path, fake_training_run):
        """A CNN run is skipped; the GIWT runs give the rows of their own weights."""
        from giwt.train.checkpoint import save_checkpoint

        split = tmp_path / "test.npz"
        tiny_store().save(split)
        metrics = []
        for name, seed in (("giwt", 0), ("giwt", 1), ("cnn", 0)):
            path = fake_training_run(name, "ds1", seed, np.ones(5))
            model, cfg = tiny_giwt(name, seed)
            save_checkpoint(path.replace("metrics.json", "checkpoint.pt"), model, cfg)
            metrics.append(path)
        cfg = OmegaConf.create(
            {
                "data": {"batch_size": 2, "catalog": {"ds1": {"map_type": "A", "task": "I"}}},
                "report": {"models": ["cnn", "giwt"], "formats": ["png"]},
                "trainer": {"threads": 1},
            }
        )
        out = giwt_attention(cfg, metrics, {"ds1": split}, tmp_path / "att", tmp_path / "a.csv")
        frame = pd.read_csv(tmp_path / "a.csv")
        assert set(frame.model) == {"giwt"} and set(frame.seeds) == {2}
        assert frame.edges.sum() == 10 and set(frame.task) == {"I"}
        assert [p.name for p in out["paths"]] == ["att.png", "a.csv"]


class TestJobs:
    """The parts are jobs of the `fusion` target only."""

    def test_fusion_schedules_them(self, tiny_dry_run):
        """`fusion` schedules tsne_knn and giwt_attention once each; `all` neither."""
        fusion = job_counts(tiny_dry_run("fusion"))
        assert fusion["tsne_knn"] == 1 and fusion["giwt_attention"] == 1, fusion
        every = job_counts(tiny_dry_run("all"))
        assert "tsne_features" in every, every
        assert "tsne_knn" not in every and "giwt_attention" not in every, every
