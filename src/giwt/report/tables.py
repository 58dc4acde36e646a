"""Tables as booktabs LaTeX plus a CSV beside each (docs/design.md#experiments-and-outputs).

Values are aggregated from the runs' saved metrics, so restyling a table never reruns
an experiment. The best value of each column is bold.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd

from giwt.config.digest import reads
from giwt.registry import labels, model_labels
from giwt.utils import write_text


def format_mean_std(values: Iterable[float], digits: int = 3) -> str:
    r"""``0.812`` for one value, ``0.812 $\pm$ 0.010`` (sample std) for several."""
    v = np.asarray(list(values), dtype=float)
    if len(v) == 0:
        return "--"
    if len(v) == 1:
        return f"{v[0]:.{digits}f}"
    return f"{v.mean():.{digits}f} $\\pm$ {v.std(ddof=1):.{digits}f}"


def best_mask(
    means: pd.DataFrame, higher_is_better: bool = True, axis: int = 0, exclude: Iterable = ()
) -> pd.DataFrame:
    """True where a value is the best of its column (axis 0) or row (axis 1).

    Rows (axis 0) or columns (axis 1) named in ``exclude`` (an oracle, say) never win.
    """
    m = means.apply(pd.to_numeric, errors="coerce").astype(float)
    eligible = (
        m.drop(index=list(exclude), errors="ignore")
        if axis == 0
        else m.drop(columns=list(exclude), errors="ignore")
    )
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
    body = styler.to_latex(hrules=True, column_format="l" + "c" * ncols, multicol_align="c")
    return (
        "\\begin{table}[t]\n\\centering\n"
        f"\\caption{{{caption}}}\n\\label{{{label}}}\n{body}\\end{{table}}\n"
    )


def write_table(tex_path: str | os.PathLike, csv_frame: pd.DataFrame, tex: str) -> None:
    """Write the LaTeX table and its CSV beside it, atomically; the CSV keeps the frame's
    index only where it labels the rows (a plain 0..n-1 range would be a column of row numbers).
    """
    write_text(tex_path, tex)
    labelled = not isinstance(csv_frame.index, pd.RangeIndex)
    write_text(Path(tex_path).with_suffix(".csv"), csv_frame.to_csv(index=labelled))


def dataset_column(dataset: str) -> str:
    """A dataset's table column header: ``ds3`` -> ``3``, any other name as it is."""
    return dataset[2:] if dataset.startswith("ds") else dataset


def dataset_order(dataset: str) -> int:
    """Sort key of a dataset name: ``ds3`` -> 3, any other name after the numbered ones."""
    return int(dataset[2:]) if dataset[2:].isdigit() else 99


def training_runs(
    metrics_files: Iterable[str | os.PathLike], extra: Sequence[str] = ()
) -> list[dict]:
    """Each training run's metrics with its per-graph test predictions (read beside it).

    Each run keeps ``dataset``, ``model``, ``seed``, ``test_acc`` and the ``extra`` keys
    of its metrics (``r_com``, say).

    Raises:
        ValueError: no files; FileNotFoundError: a run without ``test_predictions.npz``;
            KeyError: a metrics file without one of the keys.
    """
    from giwt.train.predictions import FILE_NAME, read_predictions

    keys = ("dataset", "model", "seed", "test_acc", *extra)
    runs = []
    for f in metrics_files:
        m = json.loads(Path(f).read_text())
        missing = [k for k in keys if k not in m]
        if missing:
            raise KeyError(f"{f}: the metrics lack {', '.join(missing)}")
        runs.append(
            {
                **{k: m[k] for k in keys},
                "predictions": read_predictions(Path(f).parent / FILE_NAME),
            }
        )
    if not runs:
        raise ValueError("table1: no metrics files given")
    return runs


def runs_by_cell(runs: list[dict]) -> dict[tuple[str, str], dict[int, dict]]:
    """The predictions of :func:`training_runs` by (model, dataset) cell and seed."""
    out: dict[tuple[str, str], dict[int, dict]] = {}
    for r in runs:
        out.setdefault((r["model"], r["dataset"]), {})[int(r["seed"])] = r["predictions"]
    return out


@reads("profile", "report.bootstrap", "seed")
def table1(
    metrics_files: Iterable[str | os.PathLike],
    profile: str = "",
    n_boot: int = 1000,
    seed: int = 0,
    manifests: Iterable[str | os.PathLike] = (),
    label: str = "table:expert_data_performance",
    title: str = "",
) -> tuple[pd.DataFrame, str]:
    """Table I: test accuracy of the models on the six datasets, the mean over seeds with a
    95 % interval from the crossed seed x test-graph bootstrap (:mod:`giwt.stats`).

    Returns the long CSV frame (one row per model and dataset) and the LaTeX table. With
    the datasets' ``manifests``, each row also gets its test split's mean nodes per graph
    and left share (:data:`giwt.report.split_stats.SPLIT_COLUMNS`, NaN without them),
    and the LaTeX table two rows of them.

    Raises:
        ValueError: a manifest's test graph count differs from the predictions'.
    """
    from giwt.report.split_stats import manifest_test_splits, split_columns
    from giwt.stats import accuracy_interval, correct_matrix

    splits = manifest_test_splits(manifests)
    cells_in = runs_by_cell(training_runs(metrics_files))
    model_label = model_labels()
    models = [m for m in model_label if any(k[0] == m for k in cells_in)]
    datasets = sorted({k[1] for k in cells_in}, key=dataset_order)
    cells = pd.DataFrame(
        index=[model_label[m] for m in models],
        columns=[dataset_column(d) for d in datasets],
        dtype=object,
    )
    means = pd.DataFrame(np.nan, index=cells.index, columns=cells.columns)
    rows = []
    for m in models:
        for d in datasets:
            by_seed = cells_in.get((m, d))
            if not by_seed:
                cells.loc[model_label[m], dataset_column(d)] = "--"
                continue
            correct = correct_matrix([by_seed[s] for s in sorted(by_seed)])
            ci = accuracy_interval(correct, n_boot=n_boot, seed=seed)
            per_seed = correct.mean(axis=1)
            cells.loc[model_label[m], dataset_column(d)] = format_interval(
                ci.estimate, ci.lo, ci.hi, ".3f"
            )
            means.loc[model_label[m], dataset_column(d)] = ci.estimate
            rows.append(
                {
                    "model": m,
                    "dataset": d,
                    "seeds": len(by_seed),
                    "test_graphs": correct.shape[1],
                    "test_acc_mean": ci.estimate,
                    "test_acc_std": float(np.std(per_seed, ddof=1))
                    if len(per_seed) > 1
                    else float("nan"),
                    "ci_lo": ci.lo,
                    "ci_hi": ci.hi,
                    "half_width": (ci.hi - ci.lo) / 2,
                    **split_columns(splits.get(d), correct.shape[1]),
                }
            )
    frame = pd.DataFrame(rows)
    seeds = int(frame.seeds.max())
    caption = title + (
        f"Test accuracy of the models on the expert datasets (profile "
        f"{profile or 'unknown'}, {seeds} seed{'s' if seeds > 1 else ''}): the mean "
        f"over seeds and, in brackets, a 95\\% interval from a bootstrap that "
        f"resamples seeds and test graphs."
    )
    bold = best_mask(means)
    if splits:
        caption += " The last two rows: mean nodes per test graph and left share of the test split."
        for name, col, fmt in (
            ("nodes / graph", "test_mean_nodes", ".2f"),
            ("left share", "test_left_share", ".3f"),
        ):
            cells.loc[name] = [f"{splits[d][col]:{fmt}}" if d in splits else "--" for d in datasets]
            bold.loc[name] = False
    tex = latex_table(cells, bold, caption, label)
    return frame, tex


def paired_matrices(
    runs: dict[int, dict] | None, base: dict[int, dict] | None, what: str
) -> tuple[list[int], np.ndarray, np.ndarray]:
    """The seeds two cells share and both cells' (seeds, graphs) correctness on them.

    ``runs`` and ``base`` map seed -> predictions (one cell of :func:`runs_by_cell` each);
    ``what`` names the pair in the errors.

    Raises:
        ValueError: the baseline cell is empty, or the two share no seed.
    """
    from giwt.stats import correct_matrix

    if not base:
        raise ValueError(f"{what}: the baseline has no run to pair with")
    common = sorted(set(runs or {}) & set(base))
    if not common:
        raise ValueError(f"{what}: the two share no seed")
    return (
        common,
        correct_matrix([runs[s] for s in common]),
        correct_matrix([base[s] for s in common]),
    )


@reads("profile", "report.bootstrap", "seed")
def table1_paired(
    metrics_files: Iterable[str | os.PathLike],
    profile: str = "",
    n_boot: int = 1000,
    seed: int = 0,
    baseline: str = "cnn",
    label: str = "table:paired_vs_cnn",
    title: str = "",
) -> tuple[pd.DataFrame, str]:
    """Each model minus ``baseline`` (CNN) on the same datasets, seeds and test graphs, with
    a 95 % paired bootstrap interval (seeds and graphs resampled jointly for both).

    Raises:
        ValueError: the baseline has no run on a dataset that another model has.
    """
    from giwt.stats import paired_difference_interval

    cells_in = runs_by_cell(training_runs(metrics_files))
    model_label = model_labels()
    models = [m for m in model_label if m != baseline and any(k[0] == m for k in cells_in)]
    datasets = sorted({k[1] for k in cells_in}, key=dataset_order)
    cells = pd.DataFrame(
        index=[model_label[m] for m in models],
        columns=[dataset_column(d) for d in datasets],
        dtype=object,
    )
    rows = []
    for d in datasets:
        base = cells_in.get((baseline, d))
        for m in models:
            runs = cells_in.get((m, d))
            if not runs:
                cells.loc[model_label[m], dataset_column(d)] = "--"
                continue
            common, model_correct, base_correct = paired_matrices(
                runs, base, f"table1_paired: {m} and {baseline} on {d}"
            )
            ci = paired_difference_interval(model_correct, base_correct, n_boot=n_boot, seed=seed)
            cells.loc[model_label[m], dataset_column(d)] = format_interval(
                ci.estimate, ci.lo, ci.hi, "+.3f"
            )
            rows.append(
                {
                    "model": m,
                    "baseline": baseline,
                    "dataset": d,
                    "seeds": len(common),
                    "diff_mean": ci.estimate,
                    "ci_lo": ci.lo,
                    "ci_hi": ci.hi,
                    "excludes_zero": bool(ci.lo > 0 or ci.hi < 0),
                }
            )
    frame = pd.DataFrame(rows)
    caption = title + (
        f"Each model's test accuracy minus {model_label[baseline]}'s on the same "
        f"datasets, seeds and test graphs (profile {profile or 'unknown'}), with a "
        f"95\\% paired bootstrap interval; an interval that excludes 0 is a "
        f"difference the data can tell."
    )
    none = pd.DataFrame(False, index=cells.index, columns=cells.columns)
    return frame, latex_table(cells, none, caption, label)


def format_interval(point: float, lo: float, hi: float, fmt: str) -> str:
    """``point [lo, hi]`` in ``fmt``, the interval small, as a table cell ("--" when NaN)."""
    if np.isnan(point):
        return "--"
    return f"{point:{fmt}} {{\\scriptsize [{lo:{fmt}}, {hi:{fmt}}]}}"


class _Column(NamedTuple):
    """One Table II column per task, and how its cells are shown and ranked.

    Attributes: header, metrics key, number format, scale of the shown value, whether
    higher is better, whether it has an interval, and the policies never bold in it
    besides the oracle.
    """

    header: str
    key: str
    fmt: str
    scale: float = 1.0
    higher: bool = True
    interval: bool = True
    unranked: tuple[str, ...] = ()


#: Table II's columns per task, in order (agreement beside offline accuracy,
#: and the paired APL statistics against turn-left, which is their reference).
TABLE2_COLUMNS = (
    _Column("Acc", "acc", ".3f"),
    _Column("offline Acc", "offline_acc", ".3f", interval=False),
    _Column("APL [m]", "apl", ".2f", higher=False),
    _Column("APL red. [%]", "apl_red", ".1f", scale=100.0, unranked=("left",)),
    _Column("gap closed", "gap_closed", ".2f", unranked=("left",)),
    _Column("SR", "sr", ".3f"),
)


def _table2_cell(row: pd.Series, col: _Column) -> tuple[str, float]:
    """The shown text and the ranked value of one Table II cell ("--" when missing)."""
    point = float(row.get(col.key, np.nan)) * col.scale
    if not col.interval:
        return ("--" if np.isnan(point) else f"{point:{col.fmt}}"), point
    lo, hi = (float(row.get(f"{col.key}_{e}", np.nan)) * col.scale for e in ("lo", "hi"))
    return format_interval(point, lo, hi, col.fmt), point


def table2(metrics: pd.DataFrame, profile: str = "", episodes: int | None = None) -> str:
    """Table II: per policy and task, agreement, offline Acc, APL, APL red., gap, SR.

    The columns are the rollout agreement with A*, the offline test accuracy, APL, the
    paired APL reduction against turn-left, the share of the left-to-A* gap closed, SR.

    ``metrics`` is :func:`giwt.sim.evaluate.policy_metrics` output, with the columns of
    :func:`giwt.report.rollouts.paired_apl_metrics` and ``offline_acc`` merged in (a
    missing column shows as "--"). A* (the oracle) is shown but never bold; turn-left is
    not ranked in the columns it is the reference of.
    """
    label = labels()
    policies = [p for p in label if p in set(metrics.policy)]
    tasks = [t for t in ("I", "II") if t in set(metrics.task)]
    cols = pd.MultiIndex.from_tuples(
        [(f"Task {t}", c.header) for t in tasks for c in TABLE2_COLUMNS]
    )
    rows = [label[p] for p in policies]
    cells = pd.DataFrame("--", index=rows, columns=cols, dtype=object)
    means = pd.DataFrame(np.nan, index=rows, columns=cols)
    for p in policies:
        for t in tasks:
            r = metrics[(metrics.policy == p) & (metrics.task == t)]
            if r.empty:
                continue
            for c in TABLE2_COLUMNS:
                text, value = _table2_cell(r.iloc[0], c)
                cells.loc[label[p], (f"Task {t}", c.header)] = text
                means.loc[label[p], (f"Task {t}", c.header)] = value
    bold = pd.DataFrame(False, index=rows, columns=cols)
    for (task, header), c in zip(cols, TABLE2_COLUMNS * len(tasks), strict=True):
        unranked = [label[q] for q in ("astar", *c.unranked)]
        bold[(task, header)] = best_mask(means[[(task, header)]], c.higher, exclude=unranked)[
            (task, header)
        ]
    n = f", {episodes} episodes per task and policy" if episodes else ""
    caption = (
        f"DHbug with each turn policy on new maps (profile {profile or 'unknown'}{n}). "
        "Acc: agreement of the rollout's key-point decisions with the A* label; "
        "offline Acc: test accuracy of the same checkpoint on the test split of its "
        "task's pooled expert datasets; APL [m]: the observed robot's path over each "
        "policy's successful episodes. APL red.: (APL$_\\mathrm{left}$ $-$ APL) / "
        "APL$_\\mathrm{left}$ in percent; gap closed: the share of the turn-left to "
        "A* APL gap that a policy closes (0: as turn left, 1: as A*). Both are paired "
        "by map, with APL over the moving robots that both policies (for the gap, all "
        "three) brought home, and a 95\\% percentile bootstrap interval that "
        "resamples the maps with replacement; the other intervals are 95\\% bootstrap "
        "intervals over episodes. Intervals in brackets; A* is the oracle and not "
        "ranked; bold is the best of each column."
    )
    return latex_table(cells, bold, caption, "table:ros_test")


def table3(
    episodes: pd.DataFrame, maps: int, policies: Sequence[str], profile: str = ""
) -> tuple[pd.DataFrame, str]:
    """Table III analogue: APL per map (all moving robots that arrived) over the first
    ``maps`` Task II evaluation maps, one column per policy (``report.table3_policies``).
    """
    label = labels()
    df = episodes[(episodes.task == "II") & episodes.policy.isin(list(policies))]
    scenes = sorted(set(df.scene))[:maps]
    policies = [p for p in policies if p in set(df.policy)]
    means = pd.DataFrame(
        np.nan,
        index=[str(k + 1) for k in range(len(scenes))] + ["average"],
        columns=[label[p] for p in policies],
    )
    for k, scene in enumerate(scenes):
        for p in policies:
            row = df[(df.scene == scene) & (df.policy == p)]
            if row.empty:
                continue
            ok = [
                length
                for length, r in zip(
                    row.iloc[0].moving_lengths, row.iloc[0].moving_reached, strict=False
                )
                if r
            ]
            means.loc[str(k + 1), label[p]] = np.mean(ok) if ok else np.nan
    means.loc["average"] = means.iloc[:-1].mean()
    cells = means.map(lambda v: "--" if np.isnan(v) else f"{v:.2f}")
    caption = (
        f"Average path length [m] of the robots on {len(scenes)} Task II maps "
        f"(simulated analogue of the physical test; profile {profile or 'unknown'})."
    )
    tex = latex_table(
        cells, best_mask(means, higher_is_better=False, axis=1), caption, "table:physical_test"
    )
    means.index.name = "map"
    return means, tex


@reads()
def fov_sweep_frame(metrics_files: Iterable[str | os.PathLike]) -> pd.DataFrame:
    """One row per FOV-sweep run: r_fov, model, dataset, seed, test_acc, val_acc, graphs."""
    rows = []
    for f in metrics_files:
        m = json.loads(Path(f).read_text())
        rows.append(
            {
                "r_fov": float(m["r_fov"]),
                "model": m["model"],
                "dataset": m["dataset"],
                "seed": m["seed"],
                "test_acc": m["test_acc"],
                "val_acc": m["val_acc"],
                "train_graphs": m["train_graphs"],
                "test_graphs": m["test_graphs"],
            }
        )
    if not rows:
        raise ValueError("fov_sweep_frame: no metrics files given")
    return (
        pd.DataFrame(rows).sort_values(["dataset", "model", "r_fov", "seed"]).reset_index(drop=True)
    )
