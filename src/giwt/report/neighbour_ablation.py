"""Neighbour ablation: Table I's graph models re-scored with their teammates' maps
dropped or swapped for another graph's.

See docs/design.md#neighbour-ablation.

Each trained graph model's checkpoint is scored again on its dataset's test split three
times, in the way the training's own test pass ran: as trained (which must reproduce
the run's stored test predictions graph for graph), (a) with every graph reduced to node
0 alone (:func:`drop_neighbours`), and (b) with each graph's neighbour positions kept but
their maps taken from another test graph with as many neighbours (:func:`swap_neighbours`,
donors by :func:`donor_graphs`). (a) and (b) minus as trained are paired on seeds and test
graphs, with the bootstrap of ``table1_paired``. No model is trained.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from giwt.config.digest import reads
from giwt.data.nodes import neighbour_counts, node_slots, with_nodes
from giwt.data.store import GraphStore
from giwt.registry import model_labels
from giwt.report.fusion import align, compared_models

if TYPE_CHECKING:
    import torch

log = logging.getLogger(__name__)

#: The three test passes of each checkpoint: as trained, (a) and (b).
VARIANTS = ("trained", "dropped", "swapped")
#: A training run's checkpoint, beside its ``metrics.json`` (``giwt.train.loop.train``).
CHECKPOINT_NAME = "checkpoint.pt"
#: What the test pass of training ran with, as ``metrics.json`` records it.
_RUN_SETTINGS = ("batch_size", "device", "channels_last")
#: Table rows per model: (variant or difference, row label, number format).
_ROWS = (
    ("acc_trained", "as trained", ".3f"),
    ("acc_dropped", "(a) no neighbours", ".3f"),
    ("acc_swapped", "(b) swapped maps", ".3f"),
    ("diff_dropped", "(a) - as trained", "+.3f"),
    ("diff_swapped", "(b) - as trained", "+.3f"),
)


def donor_graphs(node_ptr: np.ndarray, seed: int) -> np.ndarray:
    """The graph whose neighbour maps each graph gets in (b): one with as many neighbours.

    The graphs with n >= 1 neighbours form group n. Group by group, in ascending n, one
    generator ``np.random.default_rng(seed)`` shuffles each group of m >= 2 graphs (one
    ``permutation`` of its indices in ascending order) and every graph takes the next
    graph of the shuffled order as its donor, the last one the first. Each group is thus one
    m-cycle, a derangement: no graph keeps its own neighbours and each graph donates once.
    A group of one graph, and every graph without neighbours, is its own donor.

    Args:
        node_ptr: (G + 1,) node pointer of a store.
        seed: the generator's seed (the root ``seed``).

    Returns:
        (G,) int64 donor index of each graph.
    """
    counts = neighbour_counts(node_ptr)
    donor = np.arange(len(counts), dtype=np.int64)
    rng = np.random.default_rng(seed)
    for n in np.unique(counts[counts > 0]):
        members = np.flatnonzero(counts == n)
        if len(members) < 2:
            continue
        order = rng.permutation(members)
        donor[order] = np.roll(order, -1)
    return donor


def drop_neighbours(store: GraphStore) -> GraphStore:
    """(a) Every graph of ``store`` reduced to node 0 alone, its map, cell and labels kept."""
    store.finalize()
    roots = np.asarray(store.node_ptr[:-1], dtype=np.int64)
    return with_nodes(
        store,
        maps=store.maps[roots],
        cell=store.cell[roots],
        robot_ids=store.robot_ids[roots],
        dist=store.dist[:0],
        bearing=store.bearing[:0],
        node_ptr=np.arange(len(roots) + 1, dtype=np.int64),
    )


def swap_neighbours(store: GraphStore, donor: np.ndarray) -> GraphStore:
    """(b) ``store`` with the map of neighbour k of graph g taken from neighbour k of graph
    ``donor[g]`` (both in stored order), node 0's map and every position kept.

    Cells, distances, bearings, robot ids and labels stay the graph's own: only what the
    teammates see is another graph's (in that graph's goal frame).

    Raises:
        ValueError: not one donor per graph, or a donor with another neighbour count.
    """
    store.finalize()
    ptr = np.asarray(store.node_ptr, dtype=np.int64)
    sizes = np.diff(ptr)
    donor = np.asarray(donor, dtype=np.int64)
    if donor.shape != sizes.shape or ((donor < 0) | (donor >= len(sizes))).any():
        raise ValueError(f"swap_neighbours: {donor.shape} donors for {len(sizes)} graphs")
    bad = np.flatnonzero(sizes[donor] != sizes)
    if len(bad):
        g = int(bad[0])
        raise ValueError(
            f"swap_neighbours: graph {g} ({sizes[g] - 1} neighbours) given the neighbours "
            f"of graph {int(donor[g])} ({sizes[donor[g]] - 1})"
        )
    graph, k = node_slots(ptr)  # node 0 (k = 0) keeps its own map
    source = ptr[np.where(k == 0, graph, donor[graph])] + k
    return with_nodes(store, maps=store.maps[source])


def ablated_splits(store: GraphStore, seed: int) -> dict[str, GraphStore]:
    """The test split as trained, (a) and (b) with :func:`donor_graphs` (``seed``), by
    :data:`VARIANTS` name.
    """
    return {
        "trained": store,
        "dropped": drop_neighbours(store),
        "swapped": swap_neighbours(store, donor_graphs(store.node_ptr, seed)),
    }


def ablation_predictions(
    model: torch.nn.Module,
    splits: Mapping[str, GraphStore],
    batch_size: int,
    device: torch.device,
    batching: str = "graphs",
    target: int | None = None,
) -> dict[str, np.ndarray]:
    """Each split's predicted label per graph in store order, by the training's test pass
    (:func:`giwt.train.loop.evaluate`: eval mode, fp32, the same batches).
    """
    from giwt.train.loop import evaluate

    return {
        name: evaluate(model, split, batch_size, device, batching, target)["predicted"]
        for name, split in splits.items()
    }


def check_as_trained(
    predicted: np.ndarray,
    preds: Mapping[str, np.ndarray],
    checkpoint: str | os.PathLike,
    where: str | os.PathLike,
    note: str = "",
) -> None:
    """Refuse a re-evaluation that is not the stored one: its test accuracy, or any
    graph's predicted label, differs from the run's predictions file.

    Args:
        predicted: (G,) re-evaluated labels of the test split in store order.
        preds: the run's stored predictions (:func:`giwt.train.predictions.read_predictions`).
        checkpoint: the re-evaluated checkpoint, named in the error.
        where: the predictions file, named in the error.
        note: how the re-evaluation ran, appended to the error.

    Raises:
        ValueError: naming the checkpoint and the predictions file.
    """
    index = np.asarray(preds["index"], dtype=np.int64)
    mine = np.asarray(predicted)[index]
    stored = np.asarray(preds["predicted"])
    label = np.asarray(preds["label"])
    right, stored_right = int((mine == label).sum()), int(np.asarray(preds["correct"]).sum())
    differ = np.flatnonzero(mine != stored)
    if right != stored_right or len(differ):
        n = max(len(index), 1)
        first = f", the first at graph {int(index[differ[0]])}" if len(differ) else ""
        raise ValueError(
            f"{checkpoint}: re-evaluated on its test split, test accuracy "
            f"{right / n:.6f} with {len(differ)} of {len(index)} predicted labels "
            f"differing{first}, but {where} holds accuracy {stored_right / n:.6f}{note}: "
            "not the model or the graphs the run scored"
        )


def _run_settings(metrics_file: str | os.PathLike) -> dict[str, Any]:
    """The batch size, device and layout of a run's test pass, from its ``metrics.json``.

    Raises:
        ValueError: a setting is not recorded (naming the file).
    """
    metrics = json.loads(Path(metrics_file).read_text())
    missing = [k for k in _RUN_SETTINGS if k not in metrics]
    if missing:
        raise ValueError(
            f"{metrics_file}: no {', '.join(missing)} recorded: not a training run's metrics"
        )
    return {k: metrics[k] for k in _RUN_SETTINGS}


def _node_sizes(path: str | os.PathLike) -> np.ndarray:
    """Nodes per graph of a store file, read from its node pointer only (no maps)."""
    with np.load(path, allow_pickle=False) as z:
        return np.diff(np.asarray(z["node_ptr"], dtype=np.int64))


def _rescore(
    run: dict, splits: Mapping[str, GraphStore], batching: str, train_sizes: np.ndarray | None
) -> dict[str, np.ndarray]:
    """One run's checkpoint re-scored on ``splits`` (predicted labels in store order), the
    as-trained pass checked against the run's stored predictions.
    """
    import torch

    from giwt.train.checkpoint import load_checkpoint
    from giwt.train.loop import node_target

    settings = _run_settings(run["metrics"])
    use_cuda = settings["device"] == "cuda" and torch.cuda.is_available()
    device = torch.device("cuda" if use_cuda else "cpu")
    model, _ = load_checkpoint(run["checkpoint"], expected_model=run["model"], device=str(device))
    encoder = getattr(model, "encoder", None)
    if hasattr(encoder, "set_channels_last"):
        encoder.set_channels_last(bool(settings["channels_last"]))
    bs = int(settings["batch_size"])
    target = node_target(train_sizes, bs) if batching == "nodes" else None
    trained = {"trained": splits["trained"]}  # checked first: no ablation of another model
    predicted = ablation_predictions(model, trained, bs, device, batching, target)
    note = (
        f" (trained on {settings['device']}, re-evaluated on {device.type}, "
        f"{batching} batches of {bs})"
    )
    check_as_trained(predicted["trained"], run["predictions"], run["checkpoint"], run["file"], note)
    ablated = {v: splits[v] for v in VARIANTS[1:]}
    return {**predicted, **ablation_predictions(model, ablated, bs, device, batching, target)}


def _cell_row(correct: dict[str, np.ndarray], n_boot: int, seed: int) -> dict[str, Any]:
    """Accuracy of each variant and (a), (b) minus as trained, with their intervals."""
    from giwt.stats import accuracy_interval, paired_difference_interval

    row: dict[str, Any] = {}
    for v in VARIANTS:
        ci = accuracy_interval(correct[v], n_boot=n_boot, seed=seed)
        row.update({f"acc_{v}": ci.estimate, f"acc_{v}_lo": ci.lo, f"acc_{v}_hi": ci.hi})
    for v in VARIANTS[1:]:
        ci = paired_difference_interval(correct[v], correct["trained"], n_boot=n_boot, seed=seed)
        row.update(
            {
                f"diff_{v}": ci.estimate,
                f"diff_{v}_lo": ci.lo,
                f"diff_{v}_hi": ci.hi,
                f"diff_{v}_excludes_zero": bool(ci.lo > 0 or ci.hi < 0),
            }
        )
    for v in VARIANTS[1:]:  # share of seed x graph outcomes the ablation changes
        row[f"changed_{v}"] = float((correct[v] != correct["trained"]).mean())
    return row


@reads(
    "profile", "report.bootstrap", "report.models", "seed", "trainer.batching", "trainer.threads"
)
def neighbour_ablation(
    metrics_files: Iterable[str | os.PathLike],
    test_splits: Mapping[str, str | os.PathLike],
    train_splits: Mapping[str, str | os.PathLike] | None = None,
    models: Sequence[str] | None = None,
    profile: str = "",
    n_boot: int = 1000,
    seed: int = 0,
    batching: str = "nodes",
    threads: int | None = None,
    baseline: str = "cnn",
) -> tuple[pd.DataFrame, str]:
    """Each graph model's test accuracy as trained, (a) without neighbours and (b) with
    swapped neighbour maps, and (a), (b) minus as trained, per dataset with 95 % intervals.

    Each run's checkpoint (``checkpoint.pt`` beside its ``metrics.json``) is scored on the
    dataset's test split with the batch size, device and layout its metrics record and the
    ``batching`` of training, so the as-trained pass must give the run's stored predictions
    on every graph (else an error names the checkpoint). (a) reduces every graph to node 0;
    (b) keeps each graph's neighbour positions and gives its neighbours the maps of the
    :func:`donor_graphs` graph (``seed``): another test graph with as many neighbours, by a
    seeded derangement within each neighbour count (a group of one keeps its own). Graphs
    without neighbours are unchanged by both. Accuracies have the crossed seed x graph
    interval of Table I, differences the paired one of ``table1_paired``.

    Args:
        metrics_files: the Table I runs' ``metrics.json`` (predictions and checkpoint
            beside them); the baseline's runs and those of unlisted models are skipped.
        test_splits: dataset -> its test split's store file.
        train_splits: dataset -> its training split's store file, whose node counts set
            the batches of ``batching="nodes"`` (only the node pointer is read).
        models: the models to ablate (``report.models``, less the baseline); by default
            every model with runs.
        profile: the profile named in the caption.
        n_boot: bootstrap draws (``report.bootstrap``).
        seed: resampling and donor seed (the root ``seed``).
        batching: ``trainer.batching`` of the runs (``nodes`` or ``graphs``).
        threads: torch CPU threads (``trainer.threads``), as training used; None: unchanged.
        baseline: the model without a graph layer, left out (CNN).

    Returns:
        The CSV frame (one row per dataset and model) and the LaTeX table.

    Raises:
        ValueError: an unknown model, a dataset without its test (or, batching by nodes,
            training) split, predictions that do not align with the split, or an
            as-trained pass that differs from the stored predictions (naming the files).
    """
    import torch
    from tqdm import tqdm

    from giwt.report.tables import dataset_order, runs_by_cell, training_runs
    from giwt.train.predictions import FILE_NAME

    metrics_files = [str(f) for f in metrics_files]
    runs = training_runs(metrics_files)
    for f, r in zip(metrics_files, runs, strict=True):
        parent = Path(f).parent
        r.update(file=str(parent / FILE_NAME), checkpoint=str(parent / CHECKPOINT_NAME), metrics=f)
    compared = compared_models(runs_by_cell(runs), models, baseline, "neighbour_ablation")
    runs = sorted(
        (r for r in runs if r["model"] in compared),
        key=lambda r: (compared.index(r["model"]), int(r["seed"])),
    )
    datasets = sorted({r["dataset"] for r in runs}, key=dataset_order)
    if batching not in ("nodes", "graphs"):
        raise ValueError(f"neighbour_ablation: batching={batching!r}, not nodes or graphs")
    needed = {"test": test_splits}
    if batching == "nodes":
        needed["training"] = train_splits or {}
    for what, given in needed.items():
        missing = [d for d in datasets if d not in given]
        if missing:
            raise ValueError(f"neighbour_ablation: no {what} split given for {', '.join(missing)}")
    old_threads = torch.get_num_threads()
    if threads is not None:
        torch.set_num_threads(int(threads))
    rows: list[dict[str, Any]] = []
    try:
        with tqdm(total=len(runs), desc="neighbour ablation", mininterval=2) as bar:
            for d in datasets:
                train = (train_splits or {}).get(d) if batching == "nodes" else None
                rows += _dataset_rows(
                    [r for r in runs if r["dataset"] == d],
                    test_splits[d],
                    train,
                    batching,
                    n_boot,
                    seed,
                    bar,
                )
    finally:
        torch.set_num_threads(old_threads)
    frame = pd.DataFrame(rows)
    return frame, _latex(frame, compared, datasets, profile)


def _dataset_rows(
    runs: list[dict],
    test_split: str | os.PathLike,
    train_split: str | os.PathLike | None,
    batching: str,
    n_boot: int,
    seed: int,
    bar: Any,
) -> list[dict[str, Any]]:
    """The frame rows of one dataset: its runs (model by model, seeds in order) re-scored
    on its test split as trained, (a) and (b).
    """
    store = GraphStore.load(test_split)
    label = np.asarray(store.meta["y"])
    splits = ablated_splits(store, seed)
    train_sizes = _node_sizes(train_split) if train_split is not None else None
    counts = neighbour_counts(store.node_ptr)
    own = donor_graphs(store.node_ptr, seed) == np.arange(len(counts))
    rows = []
    for m in dict.fromkeys(r["model"] for r in runs):
        cell = [r for r in runs if r["model"] == m]
        correct: dict[str, list[np.ndarray]] = {v: [] for v in VARIANTS}
        for r in cell:
            align(r["predictions"], label, r["file"], str(test_split))
            for v, predicted in _rescore(r, splits, batching, train_sizes).items():
                correct[v].append((predicted == label).astype(np.float64))  # store order
            bar.update()
        rows.append(
            {
                "dataset": cell[0]["dataset"],
                "model": m,
                "seeds": len(cell),
                "test_graphs": len(label),
                "with_neighbours": int((counts > 0).sum()),
                "own_donor": int(((counts > 0) & own).sum()),
                **_cell_row({v: np.stack(c) for v, c in correct.items()}, n_boot, seed),
            }
        )
        log.info("neighbour ablation %s %s: %s", rows[-1]["dataset"], m, rows[-1])
    return rows


def _latex(frame: pd.DataFrame, compared: list[str], datasets: list[str], profile: str) -> str:
    """The LaTeX table of :func:`neighbour_ablation`'s frame: graph counts, then per model
    the three accuracies and the two differences, one column per dataset.
    """
    from giwt.report.tables import dataset_column, format_interval, latex_table

    label_of = model_labels()
    index = ["test graphs", "with neighbours"] + [
        f"{label_of[m]}: {name}" for m in compared for _, name, _ in _ROWS
    ]
    cells = pd.DataFrame("--", index=index, columns=[dataset_column(d) for d in datasets])
    for r in frame.to_dict("records"):
        col = dataset_column(r["dataset"])
        cells.loc["test graphs", col] = str(r["test_graphs"])
        cells.loc["with neighbours", col] = str(r["with_neighbours"])
        for key, name, fmt in _ROWS:
            text = format_interval(r[key], r[f"{key}_lo"], r[f"{key}_hi"], fmt)
            cells.loc[f"{label_of[r['model']]}: {name}", col] = text
    caption = (
        f"Neighbour ablation (profile {profile or 'unknown'}, no retraining): each graph "
        "model's test accuracy as trained, (a) with every test graph reduced to the "
        "deciding robot alone, and (b) with each graph's teammates kept where they are "
        "but their maps taken from another test graph with as many neighbours (a seeded "
        "derangement within each neighbour count), and (a), (b) minus as trained, paired "
        "on seeds and test graphs; 95\\% bootstrap intervals in brackets. Graphs without "
        "neighbours are unchanged by both."
    )
    none = pd.DataFrame(False, index=cells.index, columns=cells.columns)
    return latex_table(cells, none, caption, "table:neighbour_ablation")
