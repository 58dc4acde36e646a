"""The neighbour ablation on hand-built test splits, small models and their checkpoints.

See docs/design.md#neighbour-ablation.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import graph_meta, job_counts
from torch import nn

from giwt.data.store import GraphStore
from giwt.models import build_model, model_cfg
from giwt.report.neighbour_ablation import (
    VARIANTS,
    ablated_splits,
    ablation_predictions,
    check_as_trained,
    donor_graphs,
    drop_neighbours,
    neighbour_ablation,
    neighbour_counts,
    swap_neighbours,
)
from giwt.train.checkpoint import save_checkpoint
from giwt.train.loop import evaluate, node_target
from giwt.train.predictions import read_predictions, write_predictions
from giwt.train.predictions import test_predictions as predictions_of

ROOT = Path(__file__).resolve().parents[1]
MODELS = ["cnn", "sage", "gat", "giwt"]
GRAPH_MODELS = ["sage", "gat", "giwt"]
SMALL = {"map_size": 21, "encoder_channels": [4, 8, 8], "feature_dim": 32}
CPU = torch.device("cpu")
#: Neighbours per graph of the mixed split: groups of 0, 1, 2 and 3 neighbours, and one
#: graph alone in its group (5 neighbours).
MIXED = [0, 1, 2, 1, 0, 2, 3, 1, 2, 3, 5, 0, 1]


def ptr_of(counts) -> np.ndarray:
    """The node pointer of star graphs with ``counts`` neighbours each."""
    return np.concatenate([[0], np.cumsum(np.asarray(counts) + 1)]).astype(np.int64)


def make_store(counts, seed: int = 0, labels=None) -> GraphStore:
    """A split of star graphs with ``counts`` neighbours, random 0/1 maps and positions."""
    rng = np.random.default_rng(seed)
    ptr = ptr_of(counts)
    n, nodes = len(counts), int(ptr[-1])
    edges = nodes - n
    size = SMALL["map_size"]
    store = GraphStore(attrs={"r_fov": 2.5, "map_size": size, "resolution": 0.25, "beams": 8})
    store.maps = (rng.random((nodes, 2, size, size)) < 0.3).astype(np.uint8)
    cell = rng.integers(0, 49, nodes).astype(np.int8)
    cell[ptr[:-1]] = 24
    store.cell = cell
    store.robot_ids = np.arange(nodes, dtype=np.int16)
    store.dist = rng.uniform(0.3, 2.5, edges).astype(np.float32)
    store.bearing = rng.uniform(-np.pi, np.pi, edges).astype(np.float32)
    store.node_ptr = ptr
    y = rng.integers(0, 2, n) if labels is None else np.asarray(labels)
    store.meta = graph_meta(y)
    return store


def small_model(name: str, seed: int = 0) -> nn.Module:
    """A model of ``name`` on 21 x 21 maps (the SMALL widths of test_models), in eval mode."""
    torch.manual_seed(seed)
    return build_model(name, **SMALL).eval()


@torch.no_grad()
def logits(model: nn.Module, store: GraphStore, graphs=None) -> torch.Tensor:
    """The model's logits on ``graphs`` of ``store`` (all of them by default), one batch."""
    graphs = np.arange(len(store)) if graphs is None else np.asarray(graphs)
    return model(store.batch(graphs))


class TestDonors:
    """The donor rule of (b): seeded, within a neighbour count, never the graph itself."""

    def test_same_count_and_never_own_in_a_group(self):
        counts = np.asarray(MIXED)
        donor = donor_graphs(ptr_of(counts), seed=7)
        assert (counts[donor] == counts).all()
        for g, n in enumerate(counts):
            group = int((counts == n).sum())
            if n == 0 or group == 1:
                assert donor[g] == g, g  # nothing to swap, or no other graph to take
            else:
                assert donor[g] != g, g

    def test_each_group_is_one_cycle(self):
        """Every graph donates once, and following the donors visits the whole group."""
        counts = np.asarray(MIXED)
        donor = donor_graphs(ptr_of(counts), seed=3)
        for n in (1, 2, 3):
            members = np.flatnonzero(counts == n)
            assert sorted(donor[members]) == sorted(members), n
            seen, g = [], members[0]
            for _ in members:
                seen.append(int(g))
                g = donor[g]
            assert g == members[0] and sorted(seen) == sorted(members), n

    def test_deterministic_and_seeded(self):
        ptr = ptr_of([2] * 12 + [1] * 5)
        assert np.array_equal(donor_graphs(ptr, 0), donor_graphs(ptr, 0))
        draws = {tuple(donor_graphs(ptr, s)) for s in range(5)}
        assert len(draws) > 1

    def test_not_a_star_graph_store(self):
        with pytest.raises(ValueError, match="not a star-graph store"):
            neighbour_counts(np.array([0, 2, 2]))


class TestStores:
    """What (a) and (b) keep and replace in a split."""

    def test_drop_keeps_node_0_alone(self):
        store = make_store(MIXED)
        dropped = drop_neighbours(store)
        roots = store.node_ptr[:-1]
        assert len(dropped) == len(store) and (neighbour_counts(dropped.node_ptr) == 0).all()
        assert np.array_equal(dropped.maps, store.maps[roots])
        assert (dropped.cell == 24).all() and len(dropped.dist) == len(dropped.bearing) == 0
        assert np.array_equal(dropped.meta["y"], store.meta["y"])

    def test_swap_keeps_positions_and_takes_the_donors_maps(self):
        store = make_store(MIXED)
        donor = donor_graphs(store.node_ptr, 0)
        swapped = swap_neighbours(store, donor)
        for key in ("cell", "dist", "bearing", "node_ptr", "robot_ids"):
            assert np.array_equal(getattr(swapped, key), getattr(store, key)), key
        ptr = store.node_ptr
        for g, d in enumerate(donor):
            a, b = ptr[g], ptr[g + 1]
            assert np.array_equal(swapped.maps[a], store.maps[a]), g  # node 0's own map
            assert np.array_equal(swapped.maps[a + 1 : b], store.maps[ptr[d] + 1 : ptr[d + 1]])
        moved = [g for g in range(len(store)) if donor[g] != g]
        assert moved and all(
            not np.array_equal(swapped.maps[ptr[g] + 1], store.maps[ptr[g] + 1]) for g in moved
        )

    def test_swap_refuses_a_donor_of_another_count(self):
        store = make_store([1, 2])
        with pytest.raises(ValueError, match="graph 0 \\(1 neighbours\\) given .* graph 1"):
            swap_neighbours(store, np.array([1, 0]))


class TestPredictions:
    """Model outputs on the ablated splits."""

    @pytest.mark.parametrize("name", MODELS)
    def test_graphs_without_neighbours_are_unchanged(self, name):
        """(a) and (b) give exactly the logits of the split itself on graphs alone."""
        model = small_model(name)
        alone = make_store([0] * 5)
        for variant, split in ablated_splits(alone, seed=0).items():
            assert torch.equal(logits(model, split), logits(model, alone)), variant
        mixed = make_store(MIXED, seed=1)
        splits = ablated_splits(mixed, seed=0)
        for g in np.flatnonzero(np.asarray(MIXED) == 0):
            for variant, split in splits.items():
                assert torch.equal(logits(model, split, [g]), logits(model, mixed, [g])), (
                    variant,
                    g,
                )

    def test_cnn_ignores_the_neighbours(self):
        """The CNN's logits, and so its predictions, are the same with or without them."""
        model = small_model("cnn")
        splits = ablated_splits(make_store(MIXED, seed=2), seed=0)
        want = logits(model, splits["trained"])
        for variant in VARIANTS[1:]:
            assert torch.equal(logits(model, splits[variant]), want), variant
        predicted = ablation_predictions(model, splits, 4, CPU, "nodes", 10)
        for variant in VARIANTS[1:]:
            assert np.array_equal(predicted[variant], predicted["trained"]), variant

    def test_graph_models_see_the_neighbours(self):
        """Some logit of a graph with neighbours moves under (a) and (b) for each GNN."""
        splits = ablated_splits(make_store(MIXED, seed=2), seed=0)
        for name in GRAPH_MODELS:
            model = small_model(name)
            want = logits(model, splits["trained"])
            for variant in VARIANTS[1:]:
                assert not torch.equal(logits(model, splits[variant]), want), (name, variant)

    def test_hand_built_flip(self):
        """A SAGE model that turns right exactly when its neighbours' maps are occupied."""
        model = hand_built_sage()
        # graph 0: an occupied neighbour (right); graph 1: an empty one (left)
        store = make_store([1, 1], labels=[1, 0])
        store.maps[:] = 0
        store.maps[1] = 1
        assert donor_graphs(store.node_ptr, 0).tolist() == [1, 0]
        predicted = ablation_predictions(model, ablated_splits(store, 0), 2, CPU, "graphs")
        assert predicted["trained"].tolist() == [1, 0]  # both correct
        assert predicted["dropped"].tolist() == [0, 0]  # nobody to see: left
        assert predicted["swapped"].tolist() == [0, 1]  # each sees the other's teammate


class OccupancyEncoder(nn.Module):
    """A stand-in encoder: every feature is the map's occupied share."""

    def __init__(self, features: int) -> None:
        super().__init__()
        self.features = features

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(N, F) of each map's mean cell value."""
        return x.float().mean(dim=(1, 2, 3))[:, None].expand(-1, self.features)


def hand_built_sage() -> nn.Module:
    """SAGE whose root feature is the mean neighbour occupancy m (root weight 0, identity
    on the neighbours), and whose mapper gives right minus left = m - 1/2.
    """
    model = small_model("sage")
    f, hidden = SMALL["feature_dim"], model.mapper.lin1.out_features
    model.encoder = OccupancyEncoder(f)
    model.pos_emb = None
    with torch.no_grad():
        model.conv.lin_l.weight.copy_(torch.eye(f))
        model.conv.lin_l.bias.zero_()
        model.conv.lin_r.weight.zero_()
        model.mapper.lin1.weight.fill_(1.0 / f)
        model.mapper.lin1.bias.zero_()
        model.mapper.lin2.weight.zero_()
        model.mapper.lin2.weight[1].fill_(1.0 / hidden)
        model.mapper.lin2.bias.copy_(torch.tensor([0.5, 0.0]))
    return model.eval()


@torch.no_grad()
def spread_out(model: nn.Module, store: GraphStore) -> nn.Module:
    """``model`` with its last layer rescaled so that its right-minus-left logit has unit
    spread over ``store`` and is centred between the two middle graphs: an untrained
    model would predict one class everywhere.
    """
    lin2 = model.mapper.lin2
    lin2.bias.zero_()
    diff = logits(model, store) @ torch.tensor([-1.0, 1.0])
    lin2.weight.div_(diff.std())
    diff = torch.sort(diff / diff.std()).values
    mid = len(diff) // 2
    lin2.bias[1] = -(diff[mid - 1] + diff[mid]) / 2
    return model


#: The as-trained runs: (model, seed), each a checkpoint with its stored predictions.
RUNS = [("cnn", 0), ("sage", 0), ("sage", 1), ("giwt", 0)]
BATCH = 4


@pytest.fixture
def trained(tmp_path):
    """ds1's test and training splits and the runs of :data:`RUNS`, their predictions from
    the training's own test pass (node batches of the training split's size).
    """
    test = make_store(MIXED * 2, seed=5)
    train = make_store([1, 2, 0, 3] * 4, seed=6)
    test.save(tmp_path / "test.npz")
    train.save(tmp_path / "train.npz")
    target = node_target(np.diff(train.node_ptr), BATCH)
    files = []
    for name, seed in RUNS:
        run = tmp_path / "runs" / "ds1" / name / f"seed{seed}"
        run.mkdir(parents=True)
        model = spread_out(small_model(name, seed), test)
        save_checkpoint(run / "checkpoint.pt", model, model_cfg(name, **SMALL), {"seed": seed})
        te = evaluate(model, test, BATCH, CPU, "nodes", target)
        assert 0 < te["predicted"].mean() < 1, (name, seed)
        write_predictions(run / "test_predictions.npz", predictions_of(te["predicted"], test))
        metrics = {
            "dataset": "ds1",
            "model": name,
            "seed": seed,
            "test_acc": te["acc"],
            "batch_size": BATCH,
            "device": "cpu",
            "channels_last": True,
        }
        (run / "metrics.json").write_text(json.dumps(metrics))
        files.append(str(run / "metrics.json"))
    return {
        "metrics": files,
        "tests": {"ds1": str(tmp_path / "test.npz")},
        "trains": {"ds1": str(tmp_path / "train.npz")},
    }


def ablate(trained, **kwargs):
    """:func:`neighbour_ablation` on the fixture's runs with a few bootstrap draws."""
    return neighbour_ablation(
        trained["metrics"],
        trained["tests"],
        train_splits=trained["trains"],
        models=["cnn", "sage", "gat", "giwt"],
        profile="tiny",
        n_boot=50,
        seed=0,
        batching="nodes",
        **kwargs,
    )


class TestTable:
    """The table from real (small) checkpoints."""

    def test_rows_and_columns(self, trained):
        frame, tex = ablate(trained)
        assert list(zip(frame.dataset, frame.model, frame.seeds, strict=True)) == [
            ("ds1", "sage", 2),
            ("ds1", "giwt", 1),
        ]
        cols = ["dataset", "model", "seeds", "test_graphs", "with_neighbours", "own_donor"]
        for v in VARIANTS:
            cols += [f"acc_{v}", f"acc_{v}_lo", f"acc_{v}_hi"]
        for v in VARIANTS[1:]:
            cols += [f"diff_{v}", f"diff_{v}_lo", f"diff_{v}_hi", f"diff_{v}_excludes_zero"]
        cols += ["changed_dropped", "changed_swapped"]
        assert list(frame.columns) == cols
        counts = np.asarray(MIXED * 2)
        assert (frame.test_graphs == len(counts)).all()
        assert (frame.with_neighbours == int((counts > 0).sum())).all()
        assert (frame.own_donor == 0).all()  # the 5-neighbour graphs are two here
        assert (frame.changed_dropped > 0).all() and frame.changed_swapped.max() > 0
        for r in frame.to_dict("records"):
            stored = [
                read_predictions(Path(f).parent / "test_predictions.npz")["correct"].mean()
                for f in trained["metrics"]
                if f"/{r['model']}/" in f
            ]
            assert r["acc_trained"] == pytest.approx(np.mean(stored), abs=1e-12)
            for v in VARIANTS:
                assert r[f"acc_{v}_lo"] <= r[f"acc_{v}"] <= r[f"acc_{v}_hi"], v
            for v in VARIANTS[1:]:
                assert r[f"diff_{v}"] == pytest.approx(r[f"acc_{v}"] - r["acc_trained"])
                assert r[f"diff_{v}_lo"] <= r[f"diff_{v}"] <= r[f"diff_{v}_hi"], v
        assert "table:neighbour_ablation" in tex and "profile tiny" in tex
        assert "GraphSAGE: (a) no neighbours" in tex and "CNN" not in tex

    def test_mismatched_predictions_name_the_checkpoint_and_file(self, trained):
        run = Path(trained["metrics"][1]).parent  # sage, seed 0
        preds = read_predictions(run / "test_predictions.npz")
        preds["predicted"][3] = 1 - preds["predicted"][3]
        preds["correct"] = (preds["predicted"] == preds["label"]).astype(np.uint8)
        write_predictions(run / "test_predictions.npz", preds)
        with pytest.raises(ValueError) as err:
            ablate(trained)
        text = str(err.value)
        assert str(run / "checkpoint.pt") in text and str(run / "test_predictions.npz") in text
        assert "1 of 26 predicted labels differing, the first at graph 3" in text

    def test_check_as_trained_counts_every_graph(self):
        """Equal accuracy is not enough: two swapped predictions are refused too."""
        label = np.array([0, 1, 0, 1], dtype=np.uint8)
        stored = np.array([0, 1, 1, 1], dtype=np.uint8)
        preds = {
            "index": np.arange(4),
            "label": label,
            "predicted": stored,
            "correct": (stored == label).astype(np.uint8),
        }
        check_as_trained(stored.astype(np.int64), preds, "a/checkpoint.pt", "a/p.npz")
        other = np.array([1, 1, 0, 1])  # as many right, on other graphs
        with pytest.raises(ValueError, match=r"a/checkpoint\.pt.*2 of 4.*a/p\.npz"):
            check_as_trained(other, preds, "a/checkpoint.pt", "a/p.npz")

    def test_missing_training_split(self, trained):
        trained["trains"] = {}
        with pytest.raises(ValueError, match="no training split given for ds1"):
            ablate(trained)


def test_fusion_runs_the_neighbour_ablation(tiny_dry_run):
    """`fusion` builds the neighbour ablation once, beside the neighbour-strata table."""
    jobs = job_counts(tiny_dry_run("fusion"))
    assert jobs["neighbour_ablation"] == 1 and jobs["fusion"] == 1, jobs
    assert jobs["table1_by_neighbours"] == 1 and "train" in jobs, jobs
