"""Table I's cylinder maps with the cylinders drawn by base radius (the paper's literal
reading) beside our default, the diameter (docs/design.md#cylinder-size).

A cylinder of base radius s covers four times the area of one of diameter s, so the radius
maps are denser: less open space for the robot's own scan and more for a teammate to see.
Each reading gets Table I's accuracy with intervals, the test split's mean nodes per graph
and left share, and each model minus CNN, paired on seeds and test graphs.
"""

from __future__ import annotations

import os
from collections.abc import Iterable

import pandas as pd

from giwt.config import reads
from giwt.config.base import FUSION_BASELINE
from giwt.registry import model_labels
from giwt.report.tables import (
    dataset_column,
    dataset_order,
    format_interval,
    latex_table,
    table1,
    table1_paired,
)

#: The two readings, as ``world.cylinder_size`` names them, ours first.
SIZES = ("diameter", "radius")


def _reading(files, manifests, size: str, n_boot: int, seed: int) -> pd.DataFrame:
    """Table I's rows of one reading with the paired difference against CNN merged in."""
    acc, _ = table1(files, n_boot=n_boot, seed=seed, manifests=manifests)
    paired, _ = table1_paired(files, n_boot=n_boot, seed=seed, baseline=FUSION_BASELINE)
    diff = paired.rename(columns={"diff_mean": "diff", "ci_lo": "diff_lo", "ci_hi": "diff_hi"})[
        ["model", "dataset", "diff", "diff_lo", "diff_hi"]
    ]
    return acc.merge(diff, on=["model", "dataset"], how="left").assign(cylinder_size=size)


@reads("profile", "report.bootstrap", "seed")
def cylinder_size_table(
    radius_files: Iterable[str | os.PathLike],
    diameter_files: Iterable[str | os.PathLike],
    radius_manifests: Iterable[str | os.PathLike] = (),
    diameter_manifests: Iterable[str | os.PathLike] = (),
    profile: str = "",
    n_boot: int = 1000,
    seed: int = 0,
) -> tuple[pd.DataFrame, str]:
    """One row per reading, dataset and model: accuracy, split size and the paired
    difference against CNN (NaN for CNN itself).

    Raises:
        ValueError: a reading without CNN runs on a dataset that another model has, or a
            manifest that does not match its runs' test split.
    """
    frame = pd.concat(
        [
            _reading(diameter_files, diameter_manifests, "diameter", n_boot, seed),
            _reading(radius_files, radius_manifests, "radius", n_boot, seed),
        ],
        ignore_index=True,
    )
    order = list(model_labels())
    frame = frame.sort_values(
        ["dataset", "model", "cylinder_size"],
        key=lambda c: c.map(
            {"dataset": dataset_order, "model": order.index, "cylinder_size": SIZES.index}[c.name]
        ),
        ignore_index=True,
    )
    cols = ["cylinder_size", *[c for c in frame.columns if c != "cylinder_size"]]
    return frame[cols], _latex(frame[cols], profile)


def _latex(frame: pd.DataFrame, profile: str) -> str:
    """Rows: each model's accuracy and difference and the split's nodes per graph, under
    each reading; columns: the datasets."""
    label = model_labels()
    datasets = sorted(set(frame.dataset), key=dataset_order)
    cells = pd.DataFrame(columns=[dataset_column(d) for d in datasets], dtype=object)
    for r in frame.itertuples():
        col = dataset_column(r.dataset)
        name = f"{label[r.model]}, {r.cylinder_size}"
        cells.loc[name, col] = format_interval(r.test_acc_mean, r.ci_lo, r.ci_hi, ".3f")
        if r.model != FUSION_BASELINE:
            text = format_interval(r.diff, r.diff_lo, r.diff_hi, "+.3f")
            cells.loc[f"{label[r.model]} - CNN, {r.cylinder_size}", col] = text
        cells.loc[f"nodes / graph, {r.cylinder_size}", col] = f"{r.test_mean_nodes:.2f}"
    cells = cells.fillna("--")
    caption = (
        f"Table I's cylinder maps with the cylinders drawn by diameter (ours) and by base "
        f"radius (the paper's literal reading; profile {profile or 'unknown'}): test "
        f"accuracy, each model minus CNN paired on seeds and test graphs, 95\\% bootstrap "
        f"intervals, and the test split's mean nodes per graph."
    )
    none = pd.DataFrame(False, index=cells.index, columns=cells.columns)
    return latex_table(cells, none, caption, "table:cylinder_size")
