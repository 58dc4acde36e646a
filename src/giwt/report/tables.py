"""Tables as booktabs LaTeX plus a CSV beside each (SPEC 7).

Values are aggregated from the runs' saved metrics, so restyling a table never reruns
an experiment. The best value of each column is bold.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from giwt.utils import write_text

MODEL_LABELS = {"cnn": "CNN", "sage": "GraphSAGE", "gat": "GAT", "giwt": "GIWT"}


def format_mean_std(values: Iterable[float], digits: int = 3) -> str:
    """``0.812`` for one value, ``0.812 $\\pm$ 0.010`` (sample std) for several."""
    v = np.asarray(list(values), dtype=float)
    if len(v) == 0:
        return "--"
    if len(v) == 1:
        return f"{v[0]:.{digits}f}"
    return f"{v.mean():.{digits}f} $\\pm$ {v.std(ddof=1):.{digits}f}"


def latex_table(cells: pd.DataFrame, means: pd.DataFrame, caption: str, label: str,
                higher_is_better: dict | bool = True) -> str:
    """A booktabs table of the string ``cells``; the best mean of each column is bold.

    Args:
        cells: formatted strings, rows x columns.
        means: the numbers behind the cells (NaN where missing), same shape.
        caption, label: LaTeX caption and label.
        higher_is_better: per column (dict) or for all columns.
    """
    shown = cells.copy()
    for col in cells.columns:
        hib = higher_is_better.get(col, True) if isinstance(higher_is_better, dict) else higher_is_better
        col_means = pd.to_numeric(means[col], errors="coerce")
        if col_means.notna().any():
            best = col_means.max() if hib else col_means.min()
            for idx in cells.index[np.isclose(col_means.fillna(np.nan), best)]:
                shown.loc[idx, col] = f"\\textbf{{{cells.loc[idx, col]}}}"
    styler = shown.style.format_index(escape="latex", axis=1).format_index(escape="latex", axis=0)
    body = styler.to_latex(hrules=True, column_format="l" + "c" * len(shown.columns))
    return ("\\begin{table}[t]\n\\centering\n"
            f"\\caption{{{caption}}}\n\\label{{{label}}}\n{body}\\end{{table}}\n")


def write_table(tex_path: str | os.PathLike, csv_frame: pd.DataFrame, tex: str) -> None:
    """Write the LaTeX table and its CSV beside it, atomically."""
    write_text(tex_path, tex)
    write_text(Path(tex_path).with_suffix(".csv"), csv_frame.to_csv(index=True))


def table1(metrics_files: Iterable[str | os.PathLike], profile: str = "") -> tuple[pd.DataFrame, str]:
    """Table I: test accuracy of the models on the six datasets (mean and std over seeds).

    Returns the long CSV frame (one row per model and dataset) and the LaTeX table.
    """
    rows = [json.loads(Path(f).read_text()) for f in metrics_files]
    if not rows:
        raise ValueError("table1: no metrics files given")
    df = pd.DataFrame([{k: r[k] for k in ("dataset", "model", "seed", "test_acc")} for r in rows])
    agg = df.groupby(["model", "dataset"])["test_acc"].agg(["mean", "std", "count"]).reset_index()
    models = [m for m in MODEL_LABELS if m in set(df.model)]
    datasets = sorted(set(df.dataset), key=lambda d: int(d[2:]) if d[2:].isdigit() else 99)
    cells = pd.DataFrame(index=[MODEL_LABELS[m] for m in models],
                         columns=[d[2:] if d.startswith("ds") else d for d in datasets], dtype=object)
    means = cells.copy()
    for m in models:
        for d in datasets:
            vals = df[(df.model == m) & (df.dataset == d)].test_acc
            col = d[2:] if d.startswith("ds") else d
            cells.loc[MODEL_LABELS[m], col] = format_mean_std(vals)
            means.loc[MODEL_LABELS[m], col] = vals.mean() if len(vals) else np.nan
    seeds = int(agg["count"].max())
    caption = (f"Test accuracy of the models on the six expert datasets "
               f"(profile {profile or 'unknown'}, {seeds} seed{'s' if seeds > 1 else ''}"
               f"{', mean $\\pm$ std' if seeds > 1 else ''}).")
    tex = latex_table(cells, means, caption, "table:expert_data_performance")
    return agg.rename(columns={"mean": "test_acc_mean", "std": "test_acc_std",
                               "count": "seeds"}), tex
