"""When fusion helps: Table I's paired differences split by neighbour strata.

See docs/design.md#neighbour-strata.

Each test graph of a dataset falls into one count stratum by its number of neighbours
(0, 1, 2, 3+) and into every position stratum (ahead, abreast, behind) in which it has at
least one neighbour, by the neighbour's bearing in node 0's goal frame. Within a stratum,
each graph model minus CNN is the paired seed x graph bootstrap of ``table1_paired``
restricted to the stratum's graphs.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from giwt.config.digest import reads
from giwt.registry import model_labels

#: Position strata by the neighbour's |bearing| in node 0's goal frame [deg]: ahead below
#: AHEAD_DEG, behind above BEHIND_DEG, abreast in between (both ends included).
AHEAD_DEG = 45.0
BEHIND_DEG = 135.0
#: Count strata (neighbours per graph; the last is that many or more) and position strata.
COUNT_STRATA = ("0", "1", "2", "3+")
POSITION_STRATA = ("ahead", "abreast", "behind")
STRATA = COUNT_STRATA + POSITION_STRATA
#: A stratum with fewer test graphs than this gets no interval.
MIN_GRAPHS = 2
#: The graph-store columns read (the maps are never loaded).
_STORE_KEYS = ("node_ptr", "bearing", "meta_y")


def position_of(bearing: np.ndarray) -> np.ndarray:
    """The position stratum of each neighbour from its bearing [rad] in node 0's frame."""
    deg = np.abs(np.degrees(np.asarray(bearing, dtype=np.float64)))
    return np.where(deg < AHEAD_DEG, "ahead", np.where(deg > BEHIND_DEG, "behind", "abreast"))


def neighbour_strata(node_ptr: np.ndarray, bearing: np.ndarray) -> dict[str, np.ndarray]:
    """Per graph of a store, a bool membership array of every stratum in :data:`STRATA`.

    Args:
        node_ptr: (G + 1,) node pointer of the store (graph g has node_ptr[g+1] -
            node_ptr[g] nodes, node 0 first).
        bearing: (edges,) bearing [rad] of each edge j -> 0, graph by graph.

    Raises:
        ValueError: the edge count is not nodes minus graphs.
    """
    node_ptr = np.asarray(node_ptr, dtype=np.int64)
    n_graphs = len(node_ptr) - 1
    neighbours = np.diff(node_ptr) - 1
    if len(bearing) != int(neighbours.sum()) or (neighbours < 0).any():
        raise ValueError(
            f"{len(bearing)} edges for {n_graphs} graphs of {int(node_ptr[-1])} nodes: "
            "not a star-graph store"
        )
    out = {
        "0": neighbours == 0,
        "1": neighbours == 1,
        "2": neighbours == 2,
        "3+": neighbours >= 3,
    }
    graph_of_edge = np.repeat(np.arange(n_graphs), neighbours)
    where = position_of(bearing)
    for name in POSITION_STRATA:
        member = np.zeros(n_graphs, dtype=bool)
        member[graph_of_edge[where == name]] = True
        out[name] = member
    return out


def split_strata(path: str | os.PathLike) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The labels and :func:`neighbour_strata` of the graphs of a test split's store file.

    Reads only the node pointer, the bearings and the labels of the
    :class:`giwt.data.store.GraphStore` file, not its maps.

    Raises:
        FileNotFoundError: no such file; ValueError: not a graph store (naming the file).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such test split")
    try:
        with np.load(path, allow_pickle=False) as z:
            node_ptr, bearing, label = (z[k] for k in _STORE_KEYS)
        return np.asarray(label), neighbour_strata(node_ptr, bearing)
    except (KeyError, ValueError, OSError) as err:
        raise ValueError(f"{path}: not a giwt graph store ({err})") from err


def align(preds: Mapping[str, np.ndarray], label: np.ndarray, where: str, split: str) -> None:
    """Check that predictions cover a split's graphs once each, with the split's labels.

    Raises:
        ValueError: another graph count, indices out of range or repeated, or another
            label on some graph; the message names the predictions file and the split.
    """
    index = np.asarray(preds["index"], dtype=np.int64)
    if len(index) != len(label):
        raise ValueError(
            f"{where}: {len(index)} predictions for the {len(label)} graphs of {split}"
        )
    if len(index) and (index.min() < 0 or index.max() >= len(label)):
        raise ValueError(f"{where}: graph indices outside the {len(label)} graphs of {split}")
    if len(np.unique(index)) != len(index):
        raise ValueError(f"{where}: repeated graph indices for {split}")
    bad = np.flatnonzero(np.asarray(label)[index] != np.asarray(preds["label"]))
    if len(bad):
        raise ValueError(
            f"{where}: {len(bad)} labels differ from {split} (first at graph "
            f"{int(index[bad[0]])}): the run was scored on another build of the split"
        )


def compared_models(
    cells_in: dict,
    models: Sequence[str] | None,
    baseline: str,
    caller: str = "table1_by_neighbours",
) -> list[str]:
    """The compared models with runs, in ``model_labels`` order, every name checked."""
    known = model_labels()
    with_runs = {k[0] for k in cells_in}
    named = list(models) if models is not None else sorted(with_runs)
    unknown = sorted({m for m in [*named, baseline] if m not in known})
    if unknown:
        raise ValueError(
            f"{caller}: unknown model(s) {', '.join(unknown)} (known: {', '.join(known)})"
        )
    return [m for m in known if m in named and m in with_runs and m != baseline]


def _stratum_row(model_correct: np.ndarray, base_correct: np.ndarray, n_boot: int, seed: int):
    """Paired difference and interval on a stratum's graphs (NaN where too few)."""
    from giwt.stats import paired_difference_interval

    n = model_correct.shape[1]
    if n == 0:
        return float("nan"), float("nan"), float("nan")
    if n < MIN_GRAPHS:
        return float((model_correct - base_correct).mean()), float("nan"), float("nan")
    ci = paired_difference_interval(model_correct, base_correct, n_boot=n_boot, seed=seed)
    return ci.estimate, ci.lo, ci.hi


@reads("profile", "report.bootstrap", "report.models", "seed")
def table1_by_neighbours(
    metrics_files: Iterable[str | os.PathLike],
    test_splits: Mapping[str, str | os.PathLike],
    models: Sequence[str] | None = None,
    profile: str = "",
    n_boot: int = 1000,
    seed: int = 0,
    baseline: str = "cnn",
) -> tuple[pd.DataFrame, str]:
    """Each graph model minus ``baseline`` (CNN) per dataset and neighbour stratum, paired
    on seeds and test graphs with a 95 % interval, and the stratum's test graph count.

    A graph is in one count stratum (0, 1, 2 or 3+ neighbours) and in each position
    stratum where it has at least one neighbour: ahead (|bearing| < 45 deg in node 0's goal
    frame), behind (|bearing| > 135 deg) or abreast (otherwise), so position strata
    overlap and a graph without neighbours is in none. A stratum of 0 or 1 graphs has
    no interval (NaN; the difference too when it is empty).

    Args:
        metrics_files: the Table I runs' ``metrics.json`` (predictions beside them).
        test_splits: dataset -> its test split's store file, the graphs the predictions'
            ``index`` points into.
        models: the models to compare (``report.models``; the baseline and the models
            without runs are left out); by default every model with runs.
        profile: the profile named in the caption.
        n_boot: bootstrap draws (``report.bootstrap``).
        seed: resampling seed (the root ``seed``).
        baseline: the model subtracted.

    Returns:
        The long CSV frame (one row per dataset, stratum and model) and the LaTeX table.

    Raises:
        ValueError: an unknown model, a dataset without its test split, predictions
            that do not align with the split (naming the file), or no baseline run.
    """
    from giwt.report.tables import (
        dataset_column,
        dataset_order,
        format_interval,
        latex_table,
        paired_matrices,
        runs_by_cell,
        training_runs,
    )
    from giwt.train.predictions import FILE_NAME

    metrics_files = [str(f) for f in metrics_files]
    runs = training_runs(metrics_files)
    for f, r in zip(metrics_files, runs, strict=True):
        r["file"] = str(Path(f).parent / FILE_NAME)
    cells_in = runs_by_cell(runs)
    compared = compared_models(cells_in, models, baseline)
    datasets = sorted({k[1] for k in cells_in}, key=dataset_order)
    missing = [d for d in datasets if d not in test_splits]
    if missing:
        raise ValueError(f"table1_by_neighbours: no test split given for {', '.join(missing)}")
    rows = []
    for d in datasets:
        label, strata = split_strata(test_splits[d])
        for r in runs:
            if r["dataset"] == d:
                align(r["predictions"], label, r["file"], str(test_splits[d]))
        for m in compared:
            if not cells_in.get((m, d)):
                continue
            common, model_correct, base_correct = paired_matrices(
                cells_in[(m, d)], cells_in.get((baseline, d)), f"{m} and {baseline} on {d}"
            )
            index = np.asarray(cells_in[(m, d)][common[0]]["index"], dtype=np.int64)
            for s in STRATA:
                keep = strata[s][index]
                diff, lo, hi = _stratum_row(
                    model_correct[:, keep], base_correct[:, keep], n_boot, seed
                )
                rows.append(
                    {
                        "dataset": d,
                        "stratum": s,
                        "kind": "count" if s in COUNT_STRATA else "position",
                        "test_graphs": int(keep.sum()),
                        "model": m,
                        "baseline": baseline,
                        "seeds": len(common),
                        "diff_mean": diff,
                        "ci_lo": lo,
                        "ci_hi": hi,
                        "excludes_zero": bool(lo > 0 or hi < 0),
                    }
                )
    frame = pd.DataFrame(rows)
    label_of = model_labels()
    index = [
        f"{_stratum_name(s)}: {what}"
        for s in STRATA
        for what in ["graphs", *(label_of[m] for m in compared)]
    ]
    cells = pd.DataFrame("--", index=index, columns=[dataset_column(d) for d in datasets])
    for r in rows:
        col = dataset_column(r["dataset"])
        cells.loc[f"{_stratum_name(r['stratum'])}: graphs", col] = str(r["test_graphs"])
        text = (
            format_interval(r["diff_mean"], r["ci_lo"], r["ci_hi"], "+.3f")
            if not np.isnan(r["ci_lo"])
            else ("--" if np.isnan(r["diff_mean"]) else f"{r['diff_mean']:+.3f}")
        )
        cells.loc[f"{_stratum_name(r['stratum'])}: {label_of[r['model']]}", col] = text
    caption = (
        f"Each graph model's test accuracy minus {label_of[baseline]}'s by neighbour "
        f"stratum (profile {profile or 'unknown'}): test graphs with 0, 1, 2 or 3+ "
        f"neighbours, and with a neighbour ahead ($|\\theta| < {AHEAD_DEG:.0f}^\\circ$ in "
        f"the deciding robot's goal frame), abreast or behind "
        f"($|\\theta| > {BEHIND_DEG:.0f}^\\circ$); paired on seeds and test graphs with a "
        f"95\\% bootstrap interval (none for a stratum of fewer than {MIN_GRAPHS} graphs)."
    )
    none = pd.DataFrame(False, index=cells.index, columns=cells.columns)
    return frame, latex_table(cells, none, caption, "table:paired_by_neighbours")


def _stratum_name(stratum: str) -> str:
    """A stratum's row label: ``1 neighbour``, ``3+ neighbours``, ``neighbour ahead``."""
    if stratum in POSITION_STRATA:
        return f"neighbour {stratum}"
    return f"{stratum} neighbour{'' if stratum == '1' else 's'}"
