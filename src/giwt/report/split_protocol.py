"""The split protocol: the same datasets split 3:1:1 by map (Table I) and by sample.

See docs/design.md#splits-by-map.

The paper does not say what unit it split. Split by sample, graphs of one map (often views
of the same robots) land in training and test; split by map, no test map is trained on.
Per dataset and protocol the table gives each model's test accuracy over the seeds, each
graph model minus CNN paired on seeds and test graphs (the paired bootstrap of the paired
Table I), the test graph count and the share of test graphs on a map that training saw.
The two protocols have different test sets, so nothing is paired across them.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from giwt.config.base import FUSION_BASELINE as BASELINE
from giwt.config.base import SPLIT_BY
from giwt.config.digest import reads

if TYPE_CHECKING:  # pandas loads with the table
    import pandas as pd
#: Each protocol's column header (``by map``, ``by sample``), in ``SPLIT_BY`` order.
PROTOCOL_HEADERS = {p: f"by {p}" for p in SPLIT_BY}


class ProtocolRuns(NamedTuple):
    """One protocol's training runs and, per dataset, its train and test store files.

    Attributes:
        metrics: the runs' ``metrics.json`` (test predictions beside each).
        train: dataset -> its training split's store file.
        test: dataset -> its test split's store file, the graphs the predictions index.
    """

    metrics: Sequence[str | os.PathLike]
    train: Mapping[str, str | os.PathLike]
    test: Mapping[str, str | os.PathLike]


def store_columns(path: str | os.PathLike, *keys: str) -> tuple[np.ndarray, ...]:
    """The named arrays of a graph store file (``meta_y``...), never its maps.

    Raises:
        FileNotFoundError: no such file; ValueError: not a graph store (naming the file).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such split")
    try:
        with np.load(path, allow_pickle=False) as z:
            return tuple(np.asarray(z[k]) for k in keys)
    except (KeyError, ValueError, OSError) as err:
        raise ValueError(f"{path}: not a giwt graph store ({err})") from err


def seen_maps(test_maps: np.ndarray, train_maps: np.ndarray) -> np.ndarray:
    """Per test graph (its map index), whether a training graph comes from the same map."""
    return np.isin(np.asarray(test_maps), np.asarray(train_maps))


def _accuracy(by_seed: dict[int, dict], *, n_boot: int, seed: int) -> tuple:
    """Seeds, mean accuracy and its crossed seed x graph interval (as Table I)."""
    from giwt.stats import accuracy_interval, correct_matrix

    ci = accuracy_interval(
        correct_matrix([by_seed[s] for s in sorted(by_seed)]), n_boot=n_boot, seed=seed
    )
    return len(by_seed), ci.estimate, ci.lo, ci.hi


def _difference(runs: dict, base: dict, what: str, *, n_boot: int, seed: int) -> tuple[float, ...]:
    """Mean paired difference and its interval on the seeds both share (as paired Table I)."""
    from giwt.report.tables import paired_matrices
    from giwt.stats import paired_difference_interval

    _, model_correct, base_correct = paired_matrices(runs, base, what)
    ci = paired_difference_interval(model_correct, base_correct, n_boot=n_boot, seed=seed)
    return ci.estimate, ci.lo, ci.hi


def _protocol_rows(
    protocol: str, runs: ProtocolRuns, loaded: list[dict], shown: Sequence[str], **boot
) -> list[dict]:
    """The CSV rows of one protocol (``loaded``: its :func:`training_runs`): per dataset
    and model, accuracy and difference; ``shown[0]`` is the baseline, ``boot`` the
    bootstrap's ``n_boot`` and ``seed``.
    """
    from giwt.report.fusion import align
    from giwt.report.tables import dataset_order, runs_by_cell
    from giwt.train.predictions import FILE_NAME

    metrics = [str(f) for f in runs.metrics]
    cells = runs_by_cell(loaded)
    baseline = shown[0]
    rows = []
    for d in sorted({k[1] for k in cells}, key=dataset_order):
        if d not in runs.test or d not in runs.train:
            raise ValueError(f"split_protocol: no train and test split given for {d} by {protocol}")
        label, test_maps = store_columns(runs.test[d], "meta_y", "meta_scene_index")
        (train_maps,) = store_columns(runs.train[d], "meta_scene_index")
        seen = seen_maps(test_maps, train_maps)
        if protocol == "map" and seen.any():
            raise ValueError(
                f"{runs.test[d]}: {int(seen.sum())} test graphs lie on maps of "
                f"{runs.train[d]}: not a split by map"
            )
        for f, r in zip(metrics, loaded, strict=True):
            if r["dataset"] == d:
                align(r["predictions"], label, str(Path(f).parent / FILE_NAME), str(runs.test[d]))
        for m in shown:
            if not cells.get((m, d)):
                continue
            n_seeds, acc, lo, hi = _accuracy(cells[(m, d)], **boot)
            diff = (float("nan"),) * 3
            if m != baseline:
                what = f"split_protocol: {m} and {baseline} on {d} by {protocol}"
                diff = _difference(cells[(m, d)], cells.get((baseline, d)), what, **boot)
            rows.append(
                {
                    "dataset": d,
                    "split_by": protocol,
                    "model": m,
                    "seeds": n_seeds,
                    "test_graphs": len(label),
                    "test_maps": len(np.unique(test_maps)),
                    "seen_map_share": float(seen.mean()) if len(seen) else float("nan"),
                    "test_acc_mean": acc,
                    "ci_lo": lo,
                    "ci_hi": hi,
                    "baseline": baseline if m != baseline else "",
                    "diff_mean": diff[0],
                    "diff_lo": diff[1],
                    "diff_hi": diff[2],
                    "excludes_zero": bool(diff[1] > 0 or diff[2] < 0) if m != baseline else "",
                }
            )
    return rows


def _latex(frame: pd.DataFrame, shown: Sequence[str], profile: str) -> str:
    """The booktabs table: protocols side by side per dataset (``shown[0]``: the
    baseline), no cell bold.
    """
    import pandas as pd

    from giwt.registry import model_labels
    from giwt.report.tables import dataset_column, dataset_order, format_interval, latex_table

    label, baseline = model_labels(), shown[0]
    columns = pd.MultiIndex.from_tuples(
        [
            (f"Dataset {dataset_column(d)}", PROTOCOL_HEADERS[p])
            for d in sorted(set(frame.dataset), key=dataset_order)
            for p in SPLIT_BY
            if ((frame.dataset == d) & (frame.split_by == p)).any()
        ]
    )
    shown = [m for m in shown if m in set(frame.model)]
    index = [label[m] for m in shown]
    index += [f"{label[m]} - {label[baseline]}" for m in shown if m != baseline]
    index += ["test graphs", "on a training map"]
    cells = pd.DataFrame("--", index=index, columns=columns, dtype=object)
    for r in frame.itertuples():
        col = (f"Dataset {dataset_column(r.dataset)}", PROTOCOL_HEADERS[r.split_by])
        cells.loc[label[r.model], col] = format_interval(r.test_acc_mean, r.ci_lo, r.ci_hi, ".3f")
        if r.model != baseline:
            cells.loc[f"{label[r.model]} - {label[baseline]}", col] = format_interval(
                r.diff_mean, r.diff_lo, r.diff_hi, "+.3f"
            )
        cells.loc["test graphs", col] = str(r.test_graphs)
        cells.loc["on a training map", col] = f"{r.seen_map_share:.3f}"
    seeds = int(frame.seeds.max())
    caption = (
        f"Test accuracy with the datasets split 3:1:1 by map (Table I: no test map is "
        f"trained on) and by sample (profile {profile or 'unknown'}, {seeds} "
        f"seed{'s' if seeds > 1 else ''}): the mean over seeds with a 95\\% interval from "
        f"a bootstrap that resamples seeds and test graphs, and each model minus "
        f"{label[baseline]} paired on the same seeds and test graphs. The two protocols "
        f"test on different graphs and are not paired. Last rows: the test graphs, and "
        f"the share of them on a map that the training split also holds."
    )
    none = pd.DataFrame(False, index=cells.index, columns=cells.columns)
    return latex_table(cells, none, caption, "table:split_protocol")


@reads("profile", "report.bootstrap", "seed", "fusion.split_protocol")
def split_protocol(
    protocols: Mapping[str, ProtocolRuns],
    models: Sequence[str] | None = None,
    profile: str = "",
    n_boot: int = 1000,
    seed: int = 0,
    baseline: str = BASELINE,
) -> tuple[pd.DataFrame, str]:
    """Per dataset, protocol (split by map, by sample) and model: test accuracy and each
    model minus ``baseline`` paired on seeds and test graphs, with 95 % intervals.

    Args:
        protocols: ``map`` and/or ``sample`` -> that protocol's runs and splits.
        models: the models shown, in ``model_labels`` order (``fusion.split_protocol.models``);
            by default every model with runs.
        profile: the profile named in the caption.
        n_boot: bootstrap draws (``report.bootstrap``).
        seed: resampling seed (the root ``seed``).
        baseline: the model subtracted.

    Returns:
        The long CSV frame (one row per dataset, protocol and model) and the LaTeX table.

    Raises:
        ValueError: an unknown protocol or model, a dataset without its splits, a split by
            map whose test graphs lie on training maps, predictions that do not align with
            the test split (naming the file), or no baseline run to pair with.
    """
    import pandas as pd

    from giwt.report.fusion import compared_models
    from giwt.report.tables import runs_by_cell, training_runs

    unknown = sorted(set(protocols) - set(SPLIT_BY))
    if unknown or not protocols:
        raise ValueError(f"split_protocol: protocols {sorted(protocols)}: must be among {SPLIT_BY}")
    order = [p for p in SPLIT_BY if p in protocols]
    loaded = {p: training_runs(protocols[p].metrics) for p in order}
    cells = {k: v for p in order for k, v in runs_by_cell(loaded[p]).items()}
    shown = [baseline, *compared_models(cells, models, baseline, "split_protocol")]
    rows = []
    for p in order:
        rows += _protocol_rows(p, protocols[p], loaded[p], shown, n_boot=n_boot, seed=seed)
    frame = pd.DataFrame(rows)
    return frame, _latex(frame, shown, profile)
