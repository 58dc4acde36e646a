"""Where GIWT looks: the weight alpha + beta of each neighbour's message, by 7 x 7 cell.

See docs/design.md#features-and-attention.

:func:`giwt_attention` runs the Table I GIWT checkpoints on their test splits and averages,
per 7 x 7 cell of the neighbour, the coefficient alpha(0, j) + beta(0, j) of neighbour j's
message to node 0, drawn as one heat map per model and task.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig

from giwt.config import TASKS, dataset_spec
from giwt.config.base import GRID_CELLS
from giwt.config.digest import reads
from giwt.registry import model_labels

if TYPE_CHECKING:
    import torch
    from torch_geometric.data import Batch

    from giwt.data.store import GraphStore

log = logging.getLogger(__name__)

#: The cell of node 0 itself (the grid's centre), outlined in the heat maps.
CENTRE_CELL = GRID_CELLS * GRID_CELLS // 2


def is_giwt(model: torch.nn.Module) -> bool:
    """Whether ``model``'s graph layer is a :class:`~giwt.models.giwt_conv.GIWTConv`."""
    from giwt.models.giwt_conv import GIWTConv

    return isinstance(getattr(model, "conv", None), GIWTConv)


def edge_weights(
    conv: torch.nn.Module,
    x: torch.Tensor,
    edge_index: torch.Tensor,
    cell: torch.Tensor | None,
    dist: torch.Tensor | None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """alpha(i, j) and beta(i, j) of each given edge j -> i of a GIWTConv, in edge order.

    alpha is the layer's attention, normalised over {i} + N(i) (its returned weights, the
    self loops dropped); beta its information gain weight (``edge_beta``, the learned
    scale included). In every self term (paper, skip, root) alpha + beta is the
    coefficient of j's message W2 PF(j) in node i's sum.

    Raises:
        ValueError: ``edge_index`` holds a self loop (the layer adds its own).
    """
    if bool((edge_index[0] == edge_index[1]).any()):
        raise ValueError("edge_weights: the edges hold a self loop; the layer adds its own")
    n_edges = edge_index.size(1)
    _, (_, alpha) = conv(x, edge_index, cell=cell, dist=dist, return_attention_weights=True)
    dist = x.new_zeros(n_edges) if dist is None else dist
    return alpha[:n_edges], conv.edge_beta(dist, alpha.dtype)


def graph_attention(model: torch.nn.Module, batch: Batch) -> dict[str, np.ndarray]:
    """alpha, beta and the neighbour's ``cell`` of every edge j -> node 0 of a batch of a
    GIWT model (eval mode is the caller's), in the batch's edge order.
    """
    import torch

    from giwt.models.nets import root_index

    features = model.encode(batch)
    alpha, beta = edge_weights(
        model.conv,
        features,
        batch.edge_index,
        getattr(batch, "cell", None),
        getattr(batch, "dist", None),
    )
    to_root = torch.isin(batch.edge_index[1], root_index(batch))
    src = batch.edge_index[0][to_root]
    return {
        "alpha": alpha[to_root].detach().cpu().double().numpy(),
        "beta": beta[to_root].detach().cpu().double().numpy(),
        "cell": batch.cell[src].cpu().numpy().astype(np.int64),
    }


def split_attention(
    model: torch.nn.Module, store: GraphStore, batch_size: int
) -> dict[str, np.ndarray]:
    """:func:`graph_attention` over every graph of ``store``, ``batch_size`` graphs a batch
    in store order, without gradients.
    """
    import torch

    parts: list[dict[str, np.ndarray]] = []
    with torch.no_grad():
        for a in range(0, len(store), int(batch_size)):
            graphs = np.arange(a, min(a + int(batch_size), len(store)))
            parts.append(graph_attention(model, store.batch(graphs)))
    if not parts:
        return {k: np.zeros(0) for k in ("alpha", "beta", "cell")}
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def attention_by_cell(records: Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    """Mean alpha, beta and alpha + beta per (model, task, neighbour cell).

    Each record is one run's :func:`split_attention` with its ``model``, ``task``,
    ``dataset`` and ``seed``. A cell's mean is over every (seed, test edge) pair of the
    task's datasets: each seed weighs the same, a dataset by its edges in the cell.
    ``edges`` counts the test edges once (not once a seed). Cells without an edge get no
    row.

    Raises:
        ValueError: two seeds of one dataset disagree on the edges' cells.
    """
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for r in records:
        groups.setdefault((r["model"], r["task"]), []).append(r)
    order = list(model_labels())
    rows = []
    for model, task in sorted(groups, key=lambda g: (order.index(g[0]), TASKS.index(g[1]))):
        recs = groups[(model, task)]
        cells = np.concatenate([r["cell"] for r in recs]).astype(np.int64)
        n = GRID_CELLS * GRID_CELLS
        obs = np.bincount(cells, minlength=n)
        sums = {
            key: np.bincount(cells, weights=np.concatenate([r[key] for r in recs]), minlength=n)
            for key in ("alpha", "beta")
        }
        edges = np.zeros(n, dtype=np.int64)
        for dataset in dict.fromkeys(r["dataset"] for r in recs):
            mine = [np.asarray(r["cell"]) for r in recs if r["dataset"] == dataset]
            if any(not np.array_equal(c, mine[0]) for c in mine[1:]):
                raise ValueError(f"attention_by_cell: {model} seeds on {dataset} differ in edges")
            edges += np.bincount(mine[0].astype(np.int64), minlength=n)
        for c in np.flatnonzero(obs):
            alpha, beta = sums["alpha"][c] / obs[c], sums["beta"][c] / obs[c]
            row, col = divmod(int(c), GRID_CELLS)
            rows.append(
                {
                    "model": model,
                    "task": task,
                    "cell": int(c),
                    "row": row,
                    "col": col,
                    "edges": int(edges[c]),
                    "datasets": len({r["dataset"] for r in recs}),
                    "seeds": len({int(r["seed"]) for r in recs}),
                    "weight": alpha + beta,
                    "alpha": alpha,
                    "beta": beta,
                }
            )
    columns = ["model", "task", "cell", "row", "col", "edges", "datasets", "seeds"]
    return pd.DataFrame(rows, columns=[*columns, "weight", "alpha", "beta"])


def plot_attention(
    frame: pd.DataFrame,
    stem: str | os.PathLike,
    formats: Sequence[str] | None = None,
    models: Sequence[str] | None = None,
) -> dict:
    """One 7 x 7 heat map per model (rows) and task (columns): the mean alpha + beta of
    the neighbours in each cell, the edge count written in the cell, cells without an edge
    blank, node 0's cell outlined. Columns run along +x (toward the goal), rows along +y.

    Returns:
        ``{"grids": {(model, task): (7, 7) means, NaN where blank}, "paths": [...]}``.
    """
    import matplotlib
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    from giwt.report.figures import TEXT_WIDTH, label_of, save_figure, set_paper_style

    if frame.empty:
        raise ValueError("plot_attention: no edge to draw")
    models = list(models) if models is not None else list(dict.fromkeys(frame.model))
    tasks = [t for t in TASKS if t in set(frame.task)]
    vmax = float(frame.weight.max())
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="white")
    set_paper_style()
    side = 0.36 * TEXT_WIDTH
    fig, axes = plt.subplots(
        len(models),
        len(tasks),
        figsize=(side * len(tasks) + 0.8, side * len(models)),
        squeeze=False,
    )
    grids, image = {}, None
    for ax_row, model in zip(axes, models, strict=True):
        for ax, task in zip(ax_row, tasks, strict=True):
            rows = frame[(frame.model == model) & (frame.task == task)]
            grid = np.full((GRID_CELLS, GRID_CELLS), np.nan)
            grid[rows.row.to_numpy(int), rows.col.to_numpy(int)] = rows.weight.to_numpy(float)
            grids[(model, task)] = grid
            image = ax.imshow(grid, origin="lower", cmap=cmap, vmin=0.0, vmax=vmax)
            for r in rows.itertuples():
                dark = r.weight < 0.5 * vmax
                ax.text(
                    r.col,
                    r.row,
                    str(r.edges),
                    ha="center",
                    va="center",
                    fontsize=4,
                    color="white" if dark else "black",
                )
            centre = divmod(CENTRE_CELL, GRID_CELLS)
            ax.add_patch(
                Rectangle(
                    (centre[1] - 0.5, centre[0] - 0.5), 1, 1, fill=False, ec="#d62728", lw=0.8
                )
            )
            ax.grid(False)
            ax.set_xticks(range(GRID_CELLS))
            ax.set_yticks(range(GRID_CELLS))
            ax.tick_params(labelsize=5, length=0)
            ax.set_title(f"{label_of(model)}, Task {task}", fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("cell column (+x, toward the goal)", fontsize=6)
    for ax in axes[:, 0]:
        ax.set_ylabel("cell row (+y, left)", fontsize=6)
    bar = fig.colorbar(image, ax=axes, shrink=0.8, pad=0.02)
    bar.set_label(r"mean $\alpha(0,j) + \beta(0,j)$ (edges written in the cells)", fontsize=6)
    bar.ax.tick_params(labelsize=5)
    return {"grids": grids, "paths": save_figure(fig, stem, formats)}


@reads("data.batch_size", "data.catalog", "report.formats", "report.models", "trainer.threads")
def giwt_attention(
    cfg: DictConfig,
    metrics_files: Iterable[str | os.PathLike],
    test_splits: Mapping[str, str | os.PathLike],
    stem: str | os.PathLike,
    csv_path: str | os.PathLike,
) -> dict:
    """The figure ``giwt_attention`` and its CSV from the Table I runs and test splits.

    Every run of a model of ``report.models`` whose checkpoint (beside its
    ``metrics.json``) has a GIWT layer is run on its dataset's test split on the CPU
    (``data.batch_size`` graphs a batch, ``trainer.threads`` threads); the runs of the
    other models are skipped. The weights go to :func:`attention_by_cell` by the task of
    their dataset (``data.catalog``).

    Returns:
        ``{"frame", "grids", "paths"}`` (paths: the figure files, then the CSV).

    Raises:
        ValueError: no GIWT run, or a dataset without its test split.
    """
    import torch

    from giwt.data.store import GraphStore
    from giwt.report.neighbour_ablation import CHECKPOINT_NAME
    from giwt.report.tables import training_runs
    from giwt.train.checkpoint import load_checkpoint
    from giwt.utils import write_text

    files = [str(f) for f in metrics_files]
    runs = [
        {**r, "checkpoint": str(Path(f).parent / CHECKPOINT_NAME)}
        for f, r in zip(files, training_runs(files), strict=True)
        if r["model"] in cfg.report.models
    ]
    missing = sorted({r["dataset"] for r in runs} - set(test_splits))
    if missing:
        raise ValueError(f"giwt_attention: no test split given for {', '.join(missing)}")
    old_threads = torch.get_num_threads()
    torch.set_num_threads(int(cfg.trainer.threads))
    records: list[dict[str, Any]] = []
    try:
        for dataset in dict.fromkeys(r["dataset"] for r in runs):
            store = GraphStore.load(test_splits[dataset])
            task = dataset_spec(cfg, dataset)[1]
            for run in (r for r in runs if r["dataset"] == dataset):
                model, _ = load_checkpoint(run["checkpoint"], expected_model=run["model"])
                if not is_giwt(model):
                    log.info("giwt_attention: %s is not a GIWT model, skipped", run["model"])
                    continue
                weights = split_attention(model, store, int(cfg.data.batch_size))
                records.append({**weights, **{k: run[k] for k in ("model", "dataset", "seed")}})
                records[-1]["task"] = task
                log.info(
                    "giwt_attention: %s %s seed %s: %d edges",
                    run["model"],
                    dataset,
                    run["seed"],
                    len(weights["cell"]),
                )
    finally:
        torch.set_num_threads(old_threads)
    if not records:
        raise ValueError(
            f"giwt_attention: no GIWT model among the runs of {sorted(cfg.report.models)}"
        )
    frame = attention_by_cell(records)
    drawn = plot_attention(frame, stem, list(cfg.report.formats))
    write_text(csv_path, frame.to_csv(index=False))
    return {"frame": frame, "grids": drawn["grids"], "paths": [*drawn["paths"], Path(csv_path)]}
