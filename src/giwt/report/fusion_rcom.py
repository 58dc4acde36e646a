"""The communication radius apart from the perception radius: each graph model's paired
gain over CNN against r_com, and the A* oracle's gain from the neighbours' scans.

See docs/design.md#communication-graph and docs/design.md#intervals.

The expert data are rebuilt at every radius r_com with sensor.r_fov as it is, so each test
split holds the same graphs in the same order (node 0's map and label do not depend on
r_com) and only their neighbours change. The CNN, which reads node 0's map alone, is
trained once, at the default radius; every other model is trained at each radius and
paired with it on seeds and test graphs (the paired bootstrap of the paired Table I). The
oracle's gain and its interval, resampling maps, are those of the fusion-oracle table
(:mod:`giwt.report.fusion_oracle`) on the pooled split. That the splits hold the same
graphs, and that each run's predictions and each oracle file are of its split's graphs, is
checked, never assumed; a mismatch is refused naming the file.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from giwt.config.base import FUSION_BASELINE as BASELINE
from giwt.config.digest import reads

#: The curve of the oracle: A* on the map known from node 0's and its neighbours' scans,
#: minus from node 0's alone (``gain_neighbours`` of giwt.report.fusion_oracle).
ORACLE = "oracle"
#: Per-graph fields of a store that name a graph: equal fields at two radii, same graphs;
#: those an oracle file repeats (its ``label`` as ``y``), and the neighbours it planned with.
IDENTITY = ("y", "scene_seed", "scene_index", "snapshot", "robot")
ORACLE_IDENTITY = ("y", "scene_index", "snapshot", "robot", "neighbours")
#: The CSV's columns: every plotted number (r_com, gain, ci_lo, ci_hi) and what it rests on.
COLUMNS = (
    "pool",
    "curve",
    "baseline",
    "r_com",
    "r_fov",
    "seeds",
    "test_graphs",
    "mean_neighbours",
    "value",
    "baseline_value",
    "gain",
    "ci_lo",
    "ci_hi",
    "excludes_zero",
    "unreachable",
    "baseline_unreachable",
)


def radius_key(r: float) -> float:
    """A radius [m] as the key the sweep uses: to the centimetre, as its data tags."""
    return round(float(r), 2)


def group_files(
    keys: Iterable[Sequence], files: Iterable[str | os.PathLike]
) -> dict[str, dict[float, list[tuple[str, str]]]]:
    """(dataset, file) by pool and radius, from parallel lists: ``keys`` holds [pool,
    r_com, dataset] for each file (the pool's members in pool order).

    Raises:
        ValueError: the two lists differ in length.
    """
    keys, files = list(keys), [str(f) for f in files]
    if len(keys) != len(files):
        raise ValueError(f"{len(keys)} split keys for {len(files)} files")
    out: dict[str, dict[float, list[tuple[str, str]]]] = {}
    for (pool, r, dataset), f in zip(keys, files, strict=True):
        out.setdefault(str(pool), {}).setdefault(radius_key(r), []).append((str(dataset), f))
    return out


def read_split(members: Sequence[tuple[str, str]], r_com: float) -> dict[str, np.ndarray]:
    """The graphs of a pooled test split ((dataset, file) of its members in pool order):
    the :data:`IDENTITY` fields, the dataset and neighbours per graph, and its r_fov.

    Reads only node pointers, metadata and attributes, never the maps.

    Raises:
        ValueError: a file that is not a graph store, or one built at another r_com or
            r_fov than the others (naming the file).
    """
    parts: list[dict[str, np.ndarray]] = []
    r_fov = None
    for dataset, f in members:
        try:
            with np.load(f, allow_pickle=False) as z:
                part = {k: np.asarray(z[f"meta_{k}"]) for k in IDENTITY}
                part["neighbours"] = np.diff(np.asarray(z["node_ptr"], dtype=np.int64)) - 1
                part["dataset"] = np.full(len(part["y"]), dataset, dtype=object)
                built, fov = float(z["attr_r_com"]), float(z["attr_r_fov"])
        except (KeyError, ValueError, OSError) as err:
            raise ValueError(f"{f}: not a giwt graph store with r_com ({err})") from err
        if radius_key(built) != radius_key(r_com):
            raise ValueError(f"{f}: built with r_com={built}, read as the split at r_com={r_com}")
        if r_fov is not None and fov != r_fov:
            raise ValueError(f"{f}: built with r_fov={fov}, its pool's other members {r_fov}")
        r_fov = fov
        parts.append(part)
    if not parts:
        raise ValueError(f"no test split files at r_com={r_com}")
    out = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    out["r_fov"] = np.float64(r_fov)
    return out


def check_same_graphs(
    a: Mapping[str, np.ndarray],
    b: Mapping[str, np.ndarray],
    where_a: str,
    where_b: str,
    fields: Sequence[str] = IDENTITY,
) -> None:
    """Check that two splits hold the same graphs in the same order (equal ``fields``).

    Raises:
        ValueError: another graph count or another graph somewhere (naming both splits
            and the first graph that differs).
    """
    if len(a["y"]) != len(b["y"]):
        raise ValueError(
            f"{where_b}: {len(b['y'])} test graphs, {where_a} {len(a['y'])}: not the same graphs"
        )
    for k in fields:
        bad = np.flatnonzero(np.asarray(a[k]) != np.asarray(b[k]))
        if len(bad):
            raise ValueError(
                f"{where_b}: field {k} differs from {where_a} at graph {int(bad[0])}: not the "
                "same graphs in the same order"
            )


def split_part(split: Mapping[str, np.ndarray], dataset: str) -> dict[str, np.ndarray]:
    """The graphs of one member ``dataset`` of a pooled split (:func:`read_split`)."""
    keep = split["dataset"] == dataset
    return {k: v[keep] for k, v in split.items() if np.ndim(v) and len(v) == len(keep)}


def check_predictions(preds: Mapping[str, np.ndarray], split: dict, where: str, name: str) -> None:
    """Check that a run's predictions are of every graph of ``split``, in its order.

    Raises:
        ValueError: another count, order, label or map than the split's (naming the
            predictions file ``where`` and the split ``name``).
    """
    index = np.asarray(preds["index"], dtype=np.int64)
    if len(index) != len(split["y"]) or not np.array_equal(index, np.arange(len(index))):
        raise ValueError(
            f"{where}: {len(index)} predictions, not the {len(split['y'])} graphs of {name} "
            "in order"
        )
    for key, field in (("label", "y"), ("scene_seed", "scene_seed")):
        bad = np.flatnonzero(np.asarray(preds[key]) != split[field])
        if len(bad):
            raise ValueError(
                f"{where}: {key} differs from {name} at graph {int(bad[0])}: the run was "
                "scored on other graphs"
            )


def _row(pool: str, curve: str, base: str, r: float, split: dict, ci: tuple, **values) -> dict:
    """One CSV row; ``ci`` is (gain, lo, hi)."""
    gain, lo, hi = (float(v) for v in ci)
    return {
        "pool": pool,
        "curve": curve,
        "baseline": base,
        "r_com": r,
        "r_fov": float(split["r_fov"]),
        "test_graphs": len(split["y"]),
        "mean_neighbours": float(split["neighbours"].mean()),
        "gain": gain,
        "ci_lo": lo,
        "ci_hi": hi,
        "excludes_zero": bool(lo > 0 or hi < 0),
        **{k: float(v) for k, v in values.items()},
    }


def _baseline_radius(cells: dict, pool: str, baseline: str) -> float:
    """The one radius the baseline was trained at on ``pool``."""
    radii = sorted(r for (m, p, r) in cells if m == baseline and p == pool)
    if len(radii) != 1:
        raise ValueError(
            f"fusion_vs_rcom: the {baseline} runs on {pool} are at r_com {radii}; one radius "
            "is wanted (its input does not depend on r_com)"
        )
    return radii[0]


def rcom_gains(
    runs: Sequence[dict],
    tests: Mapping[str, Mapping[float, Sequence[tuple[str, str]]]],
    oracle: Mapping[str, Mapping[float, Sequence[tuple[str, str]]]] | None = None,
    n_boot: int = 1000,
    seed: int = 0,
    baseline: str = BASELINE,
) -> pd.DataFrame:
    """Each model's test accuracy minus the baseline's per pool and r_com, paired on seeds
    and test graphs, and the oracle's A* turn agreement with neighbours minus own scan.

    Args:
        runs: :func:`giwt.report.tables.training_runs` with ``r_com`` and ``file`` (the
            predictions file, for the errors); ``dataset`` is the pool.
        tests: pool -> r_com -> (dataset, test split file) of its members in pool order
            (:func:`group_files`), at every radius with runs, the baseline's included.
        oracle: pool -> r_com -> (dataset, oracle file) of its members
            (:func:`giwt.report.fusion_oracle.oracle_turns`); no oracle rows without it.
        n_boot: bootstrap draws (``report.bootstrap``).
        seed: resampling seed (the root ``seed``); every point resamples with it.
        baseline: the model subtracted, trained at one radius per pool.

    Returns:
        One row per (pool, curve, r_com), the columns :data:`COLUMNS`.

    Raises:
        ValueError: a split or a run that is not of the same graphs in the same order, a
            store built at another r_com, a baseline at several radii or none.
    """
    from giwt.registry import model_labels
    from giwt.report.tables import paired_matrices
    from giwt.stats import paired_difference_interval

    cells: dict[tuple[str, str, float], dict[int, dict]] = {}
    for run in runs:
        key = (run["model"], run["dataset"], radius_key(run["r_com"]))
        cells.setdefault(key, {})[int(run["seed"])] = run
    order = [m for m in model_labels() if any(k[0] == m for k in cells) and m != baseline]
    rows = []
    for pool in sorted({k[1] for k in cells}):
        r0 = _baseline_radius(cells, pool, baseline)
        split0 = read_split(tests[pool][r0], r0)
        base = cells[(baseline, pool, r0)]
        radii = {k[2] for k in cells if k[1] == pool} | set((oracle or {}).get(pool, {}))
        for r in sorted(radii):
            split = split0 if r == r0 else read_split(tests[pool][r], r)
            where = f"the test split of {pool} at r_com={r}"
            if split["r_fov"] != split0["r_fov"]:
                raise ValueError(f"{where}: built at r_fov={split['r_fov']}, not {split0['r_fov']}")
            check_same_graphs(split0, split, f"the test split of {pool} at r_com={r0}", where)
            for run in base.values():
                check_predictions(run["predictions"], split, run["file"], where)
            for m in order:
                at = cells.get((m, pool, r), {})
                if not at:
                    continue
                for run in at.values():
                    check_predictions(run["predictions"], split, run["file"], where)
                common, model_correct, base_correct = paired_matrices(
                    {s: run["predictions"] for s, run in at.items()},
                    {s: run["predictions"] for s, run in base.items()},
                    f"fusion_vs_rcom: {m} and {baseline} on {pool} at r_com={r}",
                )
                ci = paired_difference_interval(
                    model_correct, base_correct, n_boot=n_boot, seed=seed
                )
                values = {"value": model_correct.mean(), "baseline_value": base_correct.mean()}
                ci = (ci.estimate, ci.lo, ci.hi)
                rows.append(_row(pool, m, baseline, r, split, ci, seeds=len(common), **values))
            if r in (oracle or {}).get(pool, {}):
                rows.append(_oracle_row(pool, r, split, oracle[pool][r], n_boot, seed))
    frame = pd.DataFrame(rows, columns=list(COLUMNS)).astype({"seeds": "Int64"})
    rank = {c: k for k, c in enumerate([*order, ORACLE])}
    return frame.sort_values(
        ["pool", "curve", "r_com"], key=lambda c: c.map(rank) if c.name == "curve" else c
    ).reset_index(drop=True)


def _oracle_row(
    pool: str, r: float, split: dict, members: Sequence[tuple[str, str]], n_boot: int, seed: int
) -> dict:
    """The oracle's gain (neighbours minus own scan) on one pooled test split, with the map
    bootstrap of the fusion-oracle table (an unreachable turn agrees with no label).

    Raises:
        ValueError: an oracle file whose graphs are not the split's, in its order.
    """
    from giwt.expert.oracle import UNREACHABLE
    from giwt.report.fusion_oracle import group_row, read_turns

    parts = []
    for dataset, f in members:
        frame = read_turns(f)
        part = split_part(split, dataset)
        check_same_graphs(
            part,
            {
                "y": frame["label"].to_numpy(),
                "neighbours": frame["neighbour_count"].to_numpy(),
                **{k: frame[k].to_numpy() for k in ("scene_index", "snapshot", "robot")},
            },
            f"the test split of {dataset} at r_com={r}",
            f,
            ORACLE_IDENTITY,
        )
        parts.append(frame.assign(map=frame["scene_index"].map(f"{dataset}:{{}}".format)))
    frame = pd.concat(parts, ignore_index=True)
    row = group_row(frame, n_boot, seed)
    ci = (row["gain_neighbours"], row["gain_neighbours_lo"], row["gain_neighbours_hi"])
    return _row(
        pool,
        ORACLE,
        "own",
        r,
        split,
        ci,
        value=row["agree_neighbours"],
        baseline_value=row["agree_own"],
        unreachable=float((frame["neighbours"] == UNREACHABLE).mean()),
        baseline_unreachable=float((frame["own"] == UNREACHABLE).mean()),
    )


def plot_rcom_gains(
    frame: pd.DataFrame, stem: str | os.PathLike, formats: Sequence[str] | None = None
) -> dict:
    """One panel per pool: each curve's gain against r_com [m] with its 95 % interval,
    the oracle dashed beside the models, 0 and r_fov marked.

    Returns:
        ``{"lines": {(pool, curve): [(r_com, gain, lo, hi), ...]}, "paths": [...]}``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from giwt.report.figures import COLUMN_WIDTH, colour_of, label_of, save_figure, set_paper_style

    if frame.empty:
        raise ValueError("plot_rcom_gains: nothing to draw")
    set_paper_style()
    pools = list(dict.fromkeys(frame.pool))
    fig, axes = plt.subplots(
        1, len(pools), figsize=(COLUMN_WIDTH * len(pools), 2.6), squeeze=False, sharey=True
    )
    radii = sorted(set(frame.r_com))
    dodge = 0.015 * (max(radii) - min(radii) or 1.0)
    lines = {}
    for ax, pool in zip(axes[0], pools, strict=True):
        g = frame[frame.pool == pool]
        curves = list(dict.fromkeys(g.curve))  # rcom_gains' order: the models, the oracle
        for k, curve in enumerate(curves):
            c = g[g.curve == curve].sort_values("r_com")
            x = c.r_com.to_numpy() + (k - (len(curves) - 1) / 2) * dodge
            oracle = curve == ORACLE
            ax.errorbar(
                x,
                c.gain,
                yerr=np.clip([c.gain - c.ci_lo, c.ci_hi - c.gain], 0.0, None),
                label=(
                    "A* oracle: neighbours' scans too - own"
                    if oracle
                    else f"{label_of(curve)} - {label_of(c.baseline.iloc[0])}"
                ),
                color=colour_of("astar" if oracle else curve),
                ls="--" if oracle else "-",
                marker="s" if oracle else "o",
                capsize=2,
                elinewidth=0.8,
            )
            lines[(pool, curve)] = list(
                zip(
                    c.r_com.tolist(),
                    c.gain.tolist(),
                    c.ci_lo.tolist(),
                    c.ci_hi.tolist(),
                    strict=True,
                )
            )
        ax.axhline(0.0, color="0.3", lw=0.6)
        ax.axvline(float(g.r_fov.iloc[0]), color="0.5", lw=0.6, ls=":")
        ax.set_title(f"pool {pool}")
        ax.set_xticks(radii)
        ax.set_xlabel(r"communication radius $r_{com}$ [m]")
    axes[0, 0].set_ylabel("paired gain")
    axes[0, -1].legend(loc="best")
    return {"lines": lines, "paths": save_figure(fig, stem, formats)}


@reads("report.bootstrap", "report.formats", "seed")
def fusion_vs_rcom(
    metrics_files: Iterable[str | os.PathLike],
    split_keys: Sequence[Sequence],
    test_files: Sequence[str | os.PathLike],
    stem: str | os.PathLike,
    csv_path: str | os.PathLike,
    formats: Sequence[str] | None = None,
    oracle_files: Sequence[str | os.PathLike] | None = None,
    n_boot: int = 1000,
    seed: int = 0,
) -> dict:
    """The figure ``fusion_vs_rcom`` and its CSV from the sweep's runs and test splits.

    Args:
        metrics_files: the sweep's ``metrics.json`` (predictions beside them).
        split_keys: [pool, r_com, dataset] of each test split file (and oracle file).
        test_files: the test split files, parallel to ``split_keys``.
        stem: the figure's path without extension.
        csv_path: where the CSV of :func:`rcom_gains` goes.
        formats: ``report.formats``.
        oracle_files: the oracle's turn files of the same test splits, parallel to
            ``split_keys``; no oracle rows without them.
        n_boot: bootstrap draws (``report.bootstrap``).
        seed: resampling seed (the root ``seed``).

    Returns:
        ``{"frame", "lines", "paths"}`` (paths: the figure files, then the CSV).
    """
    from giwt.report.tables import training_runs
    from giwt.train.predictions import FILE_NAME
    from giwt.utils import write_text

    metrics_files = [str(f) for f in metrics_files]
    runs = training_runs(metrics_files, extra=("r_com",))
    for f, r in zip(metrics_files, runs, strict=True):
        r["file"] = str(Path(f).parent / FILE_NAME)
    tests = group_files(split_keys, test_files)
    oracle = group_files(split_keys, oracle_files) if oracle_files else None
    frame = rcom_gains(runs, tests, oracle, n_boot=n_boot, seed=seed)
    write_text(csv_path, frame.to_csv(index=False))
    drawn = plot_rcom_gains(frame, stem, formats)
    return {"frame": frame, "lines": drawn["lines"], "paths": [*drawn["paths"], Path(csv_path)]}
