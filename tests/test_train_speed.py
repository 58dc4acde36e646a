"""The fast training path: start-up checks of device and precision, the loop-free
collate, bf16 / channels-last numerics against fp32 eager, and seeded training on both.
"""

from __future__ import annotations

import logging

import numpy as np
import pytest
import torch
from omegaconf import open_dict
from torch_geometric.data import Batch

from giwt.config import ConfigError
from giwt.data.dataset import GraphBatcher, pool_stores
from giwt.data.store import GRAPH_FIELDS, GraphStore
from giwt.models import build_model
from giwt.train import runtime as rt_mod
from giwt.train.loop import (
    evaluate,
    iterate,
    node_batches,
    node_target,
    train,
    train_epoch,
)
from giwt.train.runtime import Runtime, resolve_precision, resolve_runtime

CPU = torch.device("cpu")
HAS_BF16 = rt_mod.bf16_support(CPU)[0]
needs_bf16 = pytest.mark.skipif(not HAS_BF16, reason="this CPU has no native bf16")
SMALL = {"map_size": 21, "encoder_channels": [4, 8, 8], "feature_dim": 32}
MODELS = ["cnn", "sage", "gat", "giwt"]


def make_store(
    n_graphs: int, seed: int, map_size: int = 21, signal: bool = False, max_nodes: int = 4
) -> GraphStore:
    """A store of star graphs with 1..max_nodes nodes; with ``signal`` the label is the side
    (left/right half) of node 0's map that holds a block of occupied cells.
    """
    rng = np.random.default_rng(seed)
    sizes = rng.integers(1, max_nodes + 1, n_graphs)
    nodes, edges = int(sizes.sum()), int((sizes - 1).sum())
    y = rng.integers(0, 2, n_graphs)
    maps = (rng.random((nodes, 2, map_size, map_size)) < 0.1).astype(np.uint8)
    ptr = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    if signal:
        half = map_size // 2
        for g in range(n_graphs):
            cols = slice(0, half) if y[g] == 0 else slice(half + 1, map_size)
            maps[ptr[g], 0, half - 3 : half + 3, cols] = 1
    store = GraphStore(attrs={"r_fov": 2.5, "map_size": map_size})
    store.maps, store.node_ptr = maps, ptr
    store.cell = rng.integers(0, 49, nodes).astype(np.int8)
    store.robot_ids = np.zeros(nodes, dtype=np.int16)
    store.dist = rng.uniform(0.1, 2.5, edges).astype(np.float32)
    store.bearing = rng.uniform(-np.pi, np.pi, edges).astype(np.float32)
    store.meta = {
        k: np.zeros((n_graphs, 2) if k in ("pos", "goal") else n_graphs, dtype=t)
        for k, t in GRAPH_FIELDS.items()
    }
    store.meta["y"] = y.astype(np.int64)
    return store.finalize()


class TestRuntime:
    """trainer.device / trainer.precision / trainer.channels_last, checked at start-up."""

    def test_unknown_precision_names_the_field(self):
        with pytest.raises(ConfigError, match=r"trainer\.precision='fp16'"):
            resolve_precision("fp16", CPU)

    def test_fp32_is_kept(self):
        assert resolve_precision("fp32", CPU)[0] == "fp32"

    def test_bf16_without_support_warns_then_fp32(self, monkeypatch, caplog):
        monkeypatch.setattr(rt_mod, "bf16_support", lambda device: (False, "no bf16 here"))
        with caplog.at_level(logging.WARNING, logger="giwt.train.runtime"):
            precision, why = resolve_precision("bf16", CPU)
        assert precision == "fp32" and "no bf16 here" in why
        assert any("trainer.precision=bf16" in r.message for r in caplog.records)

    @needs_bf16
    def test_bf16_where_supported(self):
        assert resolve_precision("bf16", CPU)[0] == "bf16"

    @pytest.mark.skipif(torch.cuda.is_available(), reason="a GPU is present")
    def test_cuda_without_gpu_is_an_error(self, cfg):
        with open_dict(cfg):
            cfg.trainer.device = "cuda"
        with pytest.raises(ConfigError, match=r"trainer\.device='cuda'"):
            resolve_runtime(cfg)

    def test_unknown_device_and_bad_channels_last(self, cfg):
        with open_dict(cfg):
            cfg.trainer.device = "tpu"
        with pytest.raises(ConfigError, match=r"trainer\.device='tpu'"):
            resolve_runtime(cfg)
        with open_dict(cfg):
            cfg.trainer.device, cfg.trainer.channels_last = "cpu", "yes"
        with pytest.raises(ConfigError, match=r"trainer\.channels_last"):
            resolve_runtime(cfg)

    def test_train_refuses_bad_precision_before_reading_data(self, cfg, tmp_path):
        """No dataset exists under tmp_path: the precision error must come first."""
        with open_dict(cfg):
            cfg.trainer.precision = "int8"
        with pytest.raises(ConfigError, match=r"trainer\.precision='int8'"):
            train(cfg, tmp_path / "run")


class TestCollate:
    """GraphBatcher gathers the same batches as one PyG Data per graph, with no loop."""

    def test_matches_per_graph_data(self):
        store = make_store(40, seed=1)
        graphs = np.random.default_rng(2).permutation(40)[:23]
        want = Batch.from_data_list([store[int(g)] for g in graphs])
        got = GraphBatcher(store).batch(graphs)
        assert got.num_graphs == 23
        for key in ("x", "edge_index", "dist", "bearing", "cell", "y", "batch", "ptr"):
            assert torch.equal(getattr(got, key), getattr(want, key)), key
        assert got.x.dtype == torch.uint8  # maps stay uint8 until the model converts them

    def test_single_nodes_and_one_graph(self):
        store = make_store(10, seed=3, max_nodes=1)
        got = GraphBatcher(store).batch(np.array([4]))
        assert got.edge_index.shape == (2, 0) and got.x.shape[0] == 1
        assert torch.equal(got.x, torch.from_numpy(store.maps[4:5]))

    def test_pool_keeps_order_and_one_copy(self):
        a, b = make_store(12, seed=4), make_store(9, seed=5)
        want = GraphStore.concat([make_store(12, seed=4), make_store(9, seed=5)])
        pooled = pool_stores([a, b])
        assert np.array_equal(pooled.maps, want.maps)
        assert np.array_equal(pooled.node_ptr, want.node_ptr)
        assert np.array_equal(pooled.meta["y"], want.meta["y"])
        single = make_store(5, seed=6)
        assert pool_stores([single]).maps is single.maps  # no copy of a lone dataset


class TestNodeBatches:
    """Training batches of a fixed node count (``trainer.batching=nodes``): one buffer size
    a step for the encoder, every graph once an epoch, CNN batches unchanged.
    """

    @pytest.mark.parametrize(
        "n, max_nodes, batch_size", [(2234, 5, 64), (500, 4, 32), (97, 3, 64), (40, 7, 8)]
    )
    def test_partition_with_one_node_count(self, n, max_nodes, batch_size):
        sizes = np.random.default_rng(n).integers(1, max_nodes + 1, n)
        batches = node_batches(sizes, batch_size, np.random.default_rng(1))
        assert np.array_equal(np.sort(np.concatenate(batches)), np.arange(n))  # each once
        target = node_target(sizes, batch_size)
        assert target == max(round(batch_size * sizes.mean()), sizes.max())
        counts = [int(sizes[b].sum()) for b in batches]
        assert all(c <= target for c in counts)  # no batch needs a larger buffer
        # all but the tail (where the graphs left cannot fill a batch) hold exactly target
        assert counts[:-2] == [target] * (len(counts) - 2), counts
        assert len(counts) == 1 or min(counts) >= target / 4  # a short tail was balanced
        graphs = [len(b) for b in batches[:-2]]
        assert abs(np.mean(graphs) - batch_size) <= 0.1 * batch_size if graphs else True

    def test_one_node_a_graph_slices_the_permutation(self):
        """With one node a graph (CNN) the batches are consecutive slices of the permutation,
        batch_size graphs each, but a short tail: it and the batch before are halved.
        """
        for n, want in (
            (1, [1]),
            (63, [63]),
            (64, [64]),
            (65, [33, 32]),
            (95, [48, 47]),
            (96, [64, 32]),
            (150, [64, 43, 43]),
            (1000, [64] * 15 + [40]),
        ):
            got = node_batches(np.ones(n, dtype=np.int64), 64, np.random.default_rng(n))
            assert [len(b) for b in got] == want, n
            assert np.array_equal(np.concatenate(got), np.random.default_rng(n).permutation(n))

    def test_seeded(self):
        sizes = np.random.default_rng(0).integers(1, 5, 300)
        a = node_batches(sizes, 32, np.random.default_rng(7))
        b = node_batches(sizes, 32, np.random.default_rng(7))
        c = node_batches(sizes, 32, np.random.default_rng(8))
        assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
        assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=False))

    def test_graph_larger_than_a_batch(self):
        """A graph with more nodes than batch_size x mean still gets a batch of its own."""
        sizes = np.array([1] * 30 + [40])
        batches = node_batches(sizes, 4, np.random.default_rng(0))
        assert np.array_equal(np.sort(np.concatenate(batches)), np.arange(31))
        assert all(len(b) for b in batches)
        assert node_batches(np.zeros(0, dtype=np.int64), 4, np.random.default_rng(0)) == []

    def test_iterate_nodes_feeds_fixed_node_batches(self):
        store = make_store(200, seed=12)
        batcher = GraphBatcher(store)
        nodes = [b.num_nodes for b in iterate(batcher, 16, np.random.default_rng(0), "nodes")]
        graphs = [b.num_graphs for b in iterate(batcher, 16, np.random.default_rng(0), "nodes")]
        assert sum(graphs) == 200 and len(set(nodes[:-2])) == 1
        assert [b.num_graphs for b in iterate(batcher, 16, None)] == [16] * 12 + [8]

    @pytest.mark.parametrize("name", ["cnn", "giwt"])
    def test_evaluation_does_not_depend_on_the_batches(self, name):
        """In eval mode a graph's logits do not depend on its batch: node batches at the
        training split's node count give the same loss, accuracy and per-graph predictions,
        in store order, as batches of graphs.
        """
        torch.manual_seed(0)
        model = Runtime(CPU, "fp32", True, "test").prepare(build_model(name, **SMALL))
        store = make_store(150, seed=13)
        target = node_target(np.diff(make_store(300, seed=14).node_ptr), 16)
        by_graphs = evaluate(model, store, 16, CPU)
        by_nodes = evaluate(model, store, 16, CPU, "nodes", target)
        assert np.array_equal(by_nodes["predicted"], by_graphs["predicted"])
        assert by_nodes["acc"] == by_graphs["acc"]
        assert by_nodes["confusion"] == by_graphs["confusion"]
        assert by_nodes["loss"] == pytest.approx(by_graphs["loss"], rel=1e-5)


def _logits(name: str, precision: str, channels_last: bool, train_mode: bool) -> torch.Tensor:
    torch.manual_seed(0)
    model = build_model(name, **SMALL)
    rt = Runtime(CPU, precision, channels_last, "test")
    model = rt.prepare(model).train(train_mode)
    batch = GraphBatcher(make_store(24, seed=7)).batch(np.arange(24))
    with torch.no_grad(), rt.autocast():
        return model(batch).float()


class TestNumerics:
    """Same weights and batch: the fast path's logits match fp32 eager."""

    @pytest.mark.parametrize("name", MODELS)
    @pytest.mark.parametrize("train_mode", [False, True])
    def test_channels_last_fp32_matches(self, name, train_mode):
        ref = _logits(name, "fp32", False, train_mode)
        torch.testing.assert_close(
            _logits(name, "fp32", True, train_mode), ref, rtol=1e-4, atol=1e-5
        )

    @needs_bf16
    @pytest.mark.parametrize("name", MODELS)
    @pytest.mark.parametrize("train_mode", [False, True])
    def test_bf16_within_bf16_tolerance(self, name, train_mode):
        """bf16 keeps 8 mantissa bits (2^-8 = 0.4 %); through ~10 layers the logits stay
        within a few percent of their scale, and are not identical (bf16 really ran).
        """
        ref = _logits(name, "fp32", False, train_mode)
        got = _logits(name, "bf16", True, train_mode)
        scale = float(ref.abs().max())
        assert float((got - ref).abs().max()) <= 0.05 * scale + 1e-3
        assert not torch.equal(got, ref)


def _fit(precision: str, seed: int = 0, epochs: int = 7, device: torch.device = CPU):
    """Seeded training of GIWT on a learnable synthetic task; returns the history."""
    train_store, val_store = make_store(256, seed=10, signal=True), make_store(128, 11, signal=True)
    torch.manual_seed(seed)
    rt = Runtime(device, precision, True, "test")
    model = rt.prepare(build_model("giwt", **SMALL))
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    rng = np.random.default_rng(seed)
    tr, va = GraphBatcher(train_store, rt.pin_memory), GraphBatcher(val_store, rt.pin_memory)
    history = []
    for _ in range(epochs):
        t = train_epoch(model, tr, opt, 32, rt, rng)
        history.append((t["loss"], t["acc"], evaluate(model, va, 32, device)["acc"]))
    return history


class TestSeededTraining:
    """A short seeded run: bf16 and fp32 reach the same validation accuracy."""

    @needs_bf16
    def test_bf16_val_acc_matches_fp32(self):
        """Best validation accuracy (what early stopping keeps) of each run."""
        fp32, bf16 = max(h[2] for h in _fit("fp32")), max(h[2] for h in _fit("bf16"))
        assert fp32 > 0.9  # the task is learnt, so agreement means something
        assert abs(bf16 - fp32) <= 0.02

    @needs_bf16
    def test_bf16_repeatable(self):
        """The same seed and precision give identical losses and accuracies on the CPU."""
        assert _fit("bf16", epochs=2) == _fit("bf16", epochs=2)


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_cuda_logits_match_cpu(name):
    """The same weights and batch on CUDA (bf16 autocast) and on the CPU (fp32 eager)."""
    ref = _logits(name, "fp32", False, False)
    torch.manual_seed(0)
    rt = Runtime(torch.device("cuda"), "bf16", True, "test")
    model = rt.prepare(build_model(name, **SMALL)).eval()
    batch = GraphBatcher(make_store(24, seed=7), pin_memory=True).batch(np.arange(24))
    with torch.no_grad(), rt.autocast():
        got = model(batch.to("cuda", non_blocking=True)).float().cpu()
    assert float((got - ref).abs().max()) <= 0.05 * float(ref.abs().max()) + 1e-3


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_cuda_seeded_training_matches_cpu():
    """The same seed gives the same validation accuracy within 0.005 on CPU and CUDA."""
    cpu = max(h[2] for h in _fit("bf16" if HAS_BF16 else "fp32"))
    gpu = max(h[2] for h in _fit("bf16", device=torch.device("cuda")))
    assert abs(cpu - gpu) <= 0.005
