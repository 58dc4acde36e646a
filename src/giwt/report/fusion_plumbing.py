"""The plumbing check's table: test accuracy with a teammate whose map carries the label,
beside Table I's accuracy of the same model, dataset and seed, and whether it reaches the
threshold.

See docs/design.md#plumbing-check.

A model that reads its neighbours' maps must reach the threshold on the augmented test
split (:mod:`giwt.data.plumbing`); one that does not shows that information does not flow
from a neighbour's map to the decision. The CNN sees node 0 only and is the contrast: it
must stay near its Table I accuracy. The difference to Table I is paired on seeds and test
graphs (the augmented split holds the same graphs, in the same order, with their labels).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from giwt.config.digest import reads
from giwt.registry import model_labels
from giwt.report.fusion import align

log = logging.getLogger(__name__)

#: The LaTeX columns: frame key and header.
_COLUMNS = (
    ("acc", "with label teammate"),
    ("table1_acc", "Table I"),
    ("diff", "difference"),
)


def _runs(metrics_files: Iterable[str | os.PathLike]) -> dict[tuple[str, int], dict]:
    """Each run's metrics and test predictions, with the predictions file, by (model, seed)."""
    from giwt.report.tables import training_runs
    from giwt.train.predictions import FILE_NAME

    files = [str(f) for f in metrics_files]
    out = {}
    for f, run in zip(files, training_runs(files), strict=True):
        run["file"] = str(Path(f).parent / FILE_NAME)
        out[(run["model"], int(run["seed"]))] = run
    return out


def _by_graph(run: dict) -> np.ndarray:
    """A run's 0/1 correctness per test graph, in store order (its predictions' ``index``)."""
    preds = run["predictions"]
    out = np.zeros(len(preds["index"]), dtype=np.float64)
    out[np.asarray(preds["index"], dtype=np.int64)] = np.asarray(preds["correct"])
    return out


def _row(correct: np.ndarray, base: np.ndarray, n_boot: int, seed: int) -> dict[str, float]:
    """Accuracy, Table I accuracy and their paired difference, with 95 % intervals, of the
    (seeds, graphs) correctness matrices of the check and of Table I.
    """
    from giwt.stats import accuracy_interval, paired_difference_interval

    row = {}
    for key, ci in (
        ("acc", accuracy_interval(correct, n_boot=n_boot, seed=seed)),
        ("table1_acc", accuracy_interval(base, n_boot=n_boot, seed=seed)),
        ("diff", paired_difference_interval(correct, base, n_boot=n_boot, seed=seed)),
    ):
        row.update({key: ci.estimate, f"{key}_lo": ci.lo, f"{key}_hi": ci.hi})
    return row


@reads("fusion.plumbing.threshold", "profile", "report.bootstrap", "seed")
def plumbing_table(
    metrics_files: Iterable[str | os.PathLike],
    table1_files: Iterable[str | os.PathLike],
    test_split: str | os.PathLike,
    threshold: float,
    profile: str = "",
    n_boot: int = 1000,
    seed: int = 0,
) -> tuple[pd.DataFrame, str]:
    """Each model's test accuracy on the augmented split, per seed and as the mean over
    seeds, beside its Table I accuracy on the same seeds, with 95 % intervals (crossed seed
    x graph bootstrap; the difference paired), and whether it reaches ``threshold``.

    Args:
        metrics_files: the check's runs' ``metrics.json`` (predictions beside them).
        table1_files: the Table I runs of the same models, dataset and seeds.
        test_split: the augmented test split's store file (its labels are read).
        threshold: the test accuracy a model reading its neighbours' maps must reach.
        profile: the profile named in the caption.
        n_boot: bootstrap draws (``report.bootstrap``).
        seed: resampling seed (the root ``seed``).

    Returns:
        The CSV frame (per model, one row a seed and one ``mean`` row) and the LaTeX table.

    Raises:
        ValueError: runs of several datasets, a run without its Table I run, or
            predictions that do not align with the test split (naming the files).
    """
    runs, base = _runs(metrics_files), _runs(table1_files)
    datasets = sorted({r["dataset"] for r in [*runs.values(), *base.values()]})
    if len(datasets) != 1:
        raise ValueError(f"plumbing_table: runs of {len(datasets)} datasets {datasets}, not one")
    with np.load(test_split, allow_pickle=False) as z:
        label = np.asarray(z["meta_y"])
    label_of = model_labels()
    models = [m for m in label_of if any(k[0] == m for k in runs)]
    rows: list[dict[str, Any]] = []
    for m in models:
        seeds = sorted(s for k, s in runs if k == m)
        missing = [s for s in seeds if (m, s) not in base]
        if missing:
            raise ValueError(f"plumbing_table: no Table I run of {m} for seed(s) {missing}")
        for run in [runs[(m, s)] for s in seeds] + [base[(m, s)] for s in seeds]:
            align(run["predictions"], label, run["file"], str(test_split))
        correct, table1 = (np.stack([_by_graph(c[(m, s)]) for s in seeds]) for c in (runs, base))
        groups = [(str(s), [k]) for k, s in enumerate(seeds)] + [("mean", list(range(len(seeds))))]
        for name, at in groups:
            row = _row(correct[at], table1[at], n_boot, seed)
            rows.append(
                {
                    "dataset": datasets[0],
                    "model": m,
                    "seed": name,
                    "seeds": len(seeds) if name == "mean" else 1,
                    "test_graphs": len(label),
                    **row,
                    "threshold": float(threshold),
                    "passes": bool(row["acc"] >= threshold),
                }
            )
            log.info("plumbing %s seed %s: %s", m, name, rows[-1])
    frame = pd.DataFrame(rows)
    return frame, _latex(frame, datasets[0], threshold, profile)


def _latex(frame: pd.DataFrame, dataset: str, threshold: float, profile: str) -> str:
    """The LaTeX table of :func:`plumbing_table`'s frame: a row per model and seed."""
    from giwt.report.tables import format_interval, latex_table

    label_of = model_labels()
    reach = f"reaches {threshold:g}"
    index = [
        f"{label_of[r['model']]}, "
        + ("mean over seeds" if r["seed"] == "mean" else f"seed {r['seed']}")
        for r in frame.to_dict("records")
    ]
    cells = pd.DataFrame("--", index=index, columns=[h for _, h in _COLUMNS] + [reach])
    for name, r in zip(index, frame.to_dict("records"), strict=True):
        for key, header in _COLUMNS:
            fmt = "+.3f" if key == "diff" else ".3f"
            cells.loc[name, header] = format_interval(r[key], r[f"{key}_lo"], r[f"{key}_hi"], fmt)
        cells.loc[name, reach] = "yes" if r["passes"] else "no"
    caption = (
        f"Plumbing check on dataset {dataset} (profile {profile or 'unknown'}): test "
        "accuracy when every graph has one more teammate whose map carries the label (a "
        "square of occupied cells on the side of the turn), trained and tested on such "
        f"graphs, beside Table I's accuracy of the same model and seed; a graph model must "
        f"reach {threshold:g}, and the CNN, which sees the deciding robot only, must stay "
        "near Table I. 95\\% bootstrap intervals in brackets; the difference is paired on "
        "seeds and test graphs."
    )
    none = pd.DataFrame(False, index=cells.index, columns=cells.columns)
    return latex_table(cells, none, caption, "table:fusion_plumbing")
