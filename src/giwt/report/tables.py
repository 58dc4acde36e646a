"""Tables as booktabs LaTeX plus a CSV beside each (SPEC 7).

Values are aggregated from the runs' saved metrics, so restyling a table never reruns
an experiment. The best value of each column is bold.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from giwt.config import reads
from giwt.registry import labels, model_labels
from giwt.utils import write_text


def format_mean_std(values: Iterable[float], digits: int = 3) -> str:
    """``0.812`` for one value, ``0.812 $\\pm$ 0.010`` (sample std) for several."""
    v = np.asarray(list(values), dtype=float)
    if len(v) == 0:
        return "--"
    if len(v) == 1:
        return f"{v[0]:.{digits}f}"
    return f"{v.mean():.{digits}f} $\\pm$ {v.std(ddof=1):.{digits}f}"


def best_mask(means: pd.DataFrame, higher_is_better: bool = True, axis: int = 0,
              exclude: Iterable = ()) -> pd.DataFrame:
    """True where a value is the best of its column (axis 0) or row (axis 1).

    Rows (axis 0) or columns (axis 1) named in ``exclude`` (an oracle, say) never win.
    """
    m = means.apply(pd.to_numeric, errors="coerce").astype(float)
    eligible = m.drop(index=list(exclude), errors="ignore") if axis == 0 else m.drop(
        columns=list(exclude), errors="ignore")
    best = eligible.max(axis=axis) if higher_is_better else eligible.min(axis=axis)
    mask = pd.DataFrame(False, index=m.index, columns=m.columns)
    for key, b in best.items():
        if np.isnan(b):
            continue
        if axis == 0:
            mask.loc[eligible.index, key] = np.isclose(eligible[key], b)
        else:
            mask.loc[key, eligible.columns] = np.isclose(eligible.loc[key], b)
    return mask


def latex_table(cells: pd.DataFrame, bold: pd.DataFrame, caption: str, label: str) -> str:
    """A booktabs table of the string ``cells``, bold where ``bold`` is True."""
    shown = cells.copy().astype(object)
    for idx in cells.index:
        for col in cells.columns:
            if bool(bold.loc[idx, col]):
                shown.loc[idx, col] = f"\\textbf{{{cells.loc[idx, col]}}}"
    styler = shown.style.format_index(escape="latex", axis=1).format_index(escape="latex", axis=0)
    ncols = len(shown.columns)
    body = styler.to_latex(hrules=True, column_format="l" + "c" * ncols,
                           multicol_align="c")
    return ("\\begin{table}[t]\n\\centering\n"
            f"\\caption{{{caption}}}\n\\label{{{label}}}\n{body}\\end{{table}}\n")


def write_table(tex_path: str | os.PathLike, csv_frame: pd.DataFrame, tex: str) -> None:
    """Write the LaTeX table and its CSV beside it, atomically."""
    write_text(tex_path, tex)
    write_text(Path(tex_path).with_suffix(".csv"), csv_frame.to_csv(index=True))


@reads("profile")
def table1(metrics_files: Iterable[str | os.PathLike], profile: str = "") -> tuple[pd.DataFrame, str]:
    """Table I: test accuracy of the models on the six datasets (mean and std over seeds).

    Returns the long CSV frame (one row per model and dataset) and the LaTeX table.
    """
    rows = [json.loads(Path(f).read_text()) for f in metrics_files]
    if not rows:
        raise ValueError("table1: no metrics files given")
    df = pd.DataFrame([{k: r[k] for k in ("dataset", "model", "seed", "test_acc")} for r in rows])
    agg = df.groupby(["model", "dataset"])["test_acc"].agg(["mean", "std", "count"]).reset_index()
    model_label = model_labels()
    models = [m for m in model_label if m in set(df.model)]
    datasets = sorted(set(df.dataset), key=lambda d: int(d[2:]) if d[2:].isdigit() else 99)
    cells = pd.DataFrame(index=[model_label[m] for m in models],
                         columns=[d[2:] if d.startswith("ds") else d for d in datasets], dtype=object)
    means = cells.copy()
    for m in models:
        for d in datasets:
            vals = df[(df.model == m) & (df.dataset == d)].test_acc
            col = d[2:] if d.startswith("ds") else d
            cells.loc[model_label[m], col] = format_mean_std(vals)
            means.loc[model_label[m], col] = vals.mean() if len(vals) else np.nan
    seeds = int(agg["count"].max())
    spread = ", mean $\\pm$ std" if seeds > 1 else ""
    caption = (f"Test accuracy of the models on the six expert datasets "
               f"(profile {profile or 'unknown'}, {seeds} seed{'s' if seeds > 1 else ''}"
               f"{spread}).")
    tex = latex_table(cells, best_mask(means), caption, "table:expert_data_performance")
    return agg.rename(columns={"mean": "test_acc_mean", "std": "test_acc_std",
                               "count": "seeds"}), tex




def _ci(point: float, lo: float, hi: float, fmt: str) -> str:
    if np.isnan(point):
        return "--"
    return f"{point:{fmt}} {{\\scriptsize [{lo:{fmt}}, {hi:{fmt}}]}}"


def table2(metrics: pd.DataFrame, profile: str = "", episodes: int | None = None) -> str:
    """Table II: Acc / APL / SR per policy on Tasks I and II with 95 % bootstrap intervals.

    ``metrics`` is :func:`giwt.sim.evaluate.policy_metrics` output. A* (the oracle) is
    shown but never bold.
    """
    label = labels()
    policies = [p for p in label if p in set(metrics.policy)]
    tasks = [t for t in ("I", "II") if t in set(metrics.task)]
    cols = pd.MultiIndex.from_tuples([(f"Task {t}", k) for t in tasks
                                      for k in ("Acc", "APL [m]", "SR")])
    rows = [label[p] for p in policies]
    cells = pd.DataFrame("--", index=rows, columns=cols, dtype=object)
    means = pd.DataFrame(np.nan, index=rows, columns=cols)
    for p in policies:
        for t in tasks:
            r = metrics[(metrics.policy == p) & (metrics.task == t)]
            if r.empty:
                continue
            r = r.iloc[0]
            for key, name, fmt in (("acc", "Acc", ".3f"), ("apl", "APL [m]", ".2f"),
                                   ("sr", "SR", ".3f")):
                cells.loc[label[p], (f"Task {t}", name)] = _ci(
                    r[key], r[f"{key}_lo"], r[f"{key}_hi"], fmt)
                means.loc[label[p], (f"Task {t}", name)] = r[key]
    bold = pd.DataFrame(False, index=rows, columns=cols)
    for col in cols:
        hib = col[1] != "APL [m]"
        bold[col] = best_mask(means[[col]], hib, exclude=["A*"])[col]
    n = f", {episodes} episodes per task and policy" if episodes else ""
    caption = (f"DHbug with each turn policy on new maps (profile {profile or 'unknown'}{n}; "
               "95\\% bootstrap intervals in brackets; A* is the oracle and not ranked).")
    return latex_table(cells, bold, caption, "table:ros_test")


def table3(episodes: pd.DataFrame, maps: int, policies: Sequence[str], profile: str = ""
           ) -> tuple[pd.DataFrame, str]:
    """Table III analogue: APL per map (all moving robots that arrived) over the first
    ``maps`` Task II evaluation maps, one column per policy (``report.table3_policies``)."""
    label = labels()
    df = episodes[(episodes.task == "II") & episodes.policy.isin(list(policies))]
    scenes = sorted(set(df.scene))[:maps]
    policies = [p for p in policies if p in set(df.policy)]
    means = pd.DataFrame(np.nan, index=[str(k + 1) for k in range(len(scenes))] + ["average"],
                         columns=[label[p] for p in policies])
    for k, scene in enumerate(scenes):
        for p in policies:
            row = df[(df.scene == scene) & (df.policy == p)]
            if row.empty:
                continue
            ok = [l for l, r in zip(row.iloc[0].moving_lengths, row.iloc[0].moving_reached) if r]
            means.loc[str(k + 1), label[p]] = np.mean(ok) if ok else np.nan
    means.loc["average"] = means.iloc[:-1].mean()
    cells = means.map(lambda v: "--" if np.isnan(v) else f"{v:.2f}")
    caption = (f"Average path length [m] of the robots on {len(scenes)} Task II maps "
               f"(simulated analogue of the physical test; profile {profile or 'unknown'}).")
    tex = latex_table(cells, best_mask(means, higher_is_better=False, axis=1), caption,
                      "table:physical_test")
    means.index.name = "map"
    return means, tex


@reads()
def fov_sweep_frame(metrics_files: Iterable[str | os.PathLike]) -> pd.DataFrame:
    """One row per FOV-sweep run: r_fov, model, dataset, seed, test_acc, val_acc, graphs."""
    rows = []
    for f in metrics_files:
        m = json.loads(Path(f).read_text())
        rows.append({"r_fov": float(m["r_fov"]), "model": m["model"], "dataset": m["dataset"],
                     "seed": m["seed"], "test_acc": m["test_acc"], "val_acc": m["val_acc"],
                     "train_graphs": m["train_graphs"], "test_graphs": m["test_graphs"]})
    if not rows:
        raise ValueError("fov_sweep_frame: no metrics files given")
    return pd.DataFrame(rows).sort_values(["dataset", "model", "r_fov", "seed"]).reset_index(drop=True)

