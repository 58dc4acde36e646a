"""How much there is to fuse: the fusion oracle's turns against the expert label.

See docs/design.md#fusion-oracle.

Per test graph, the oracle (:func:`giwt.expert.oracle.known_map_turns`) plans the
expert's turn on the map known from node 0's own scan, from node 0 and its graph
neighbours, and from the whole team. Per dataset, and per task with its datasets pooled,
the table gives each source's agreement with the label, the paired gains of the
neighbours and of the team over the own scan, and the share of decisions that fusion
flips, to the label (right) and away from it (wrong). An unreachable turn is a miss and is
also counted on its own. Intervals are 95 % bootstrap intervals that resample maps (a
test graph's ``scene_index``, within its dataset), as the rollout statistics do.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig

from giwt.config.digest import reads
from giwt.expert.oracle import SOURCES, UNREACHABLE

#: The per-graph columns of an oracle file: where the graph is, its label and the turns.
TURN_COLUMNS = ("graph", "scene_index", "snapshot", "robot", "task", "neighbour_count", "label")
#: Fused sources compared with the own scan (each one's gain and flips).
FUSED = ("neighbours", "team")
#: The table's statistics, each a share of the group's test graphs.
STATISTICS = (
    *(f"agree_{s}" for s in SOURCES),
    *(f"gain_{s}" for s in FUSED),
    *(f"flip_{s}{part}" for s in FUSED for part in ("", "_right", "_wrong")),
)
#: A group of fewer maps than this gets no interval.
MIN_MAPS = 2
#: Row labels of the LaTeX table.
_ROW_LABELS = {
    "agree_own": "agreement: own scan",
    "agree_neighbours": "agreement: with neighbours",
    "agree_team": "agreement: whole team",
    "gain_neighbours": "neighbours minus own",
    "gain_team": "team minus own",
    "flip_neighbours": "flipped by neighbours",
    "flip_neighbours_right": "flipped by neighbours: to the label",
    "flip_neighbours_wrong": "flipped by neighbours: away from it",
    "flip_team": "flipped by team",
    "flip_team_right": "flipped by team: to the label",
    "flip_team_wrong": "flipped by team: away from it",
}


def turns_frame(store, turns: Mapping[str, np.ndarray], tasks: np.ndarray) -> pd.DataFrame:
    """The per-graph oracle frame of a store: :data:`TURN_COLUMNS` and one column per source.

    Args:
        store: the :class:`giwt.data.store.GraphStore` the turns were planned for.
        turns: :func:`giwt.expert.oracle.known_map_turns` of the store.
        tasks: (G,) the task (``I``/``II``) of each graph's map.
    """
    meta = store.meta
    frame = pd.DataFrame(
        {
            "graph": np.arange(len(store)),
            "scene_index": np.asarray(meta["scene_index"], dtype=np.int64),
            "snapshot": np.asarray(meta["snapshot"], dtype=np.int64),
            "robot": np.asarray(meta["robot"], dtype=np.int64),
            "task": np.asarray(tasks, dtype=object),
            "neighbour_count": np.diff(np.asarray(store.node_ptr)) - 1,
            "label": np.asarray(meta["y"], dtype=np.int64),
        }
    )
    for name in SOURCES:
        frame[name] = np.asarray(turns[name], dtype=np.int64)
    return frame


@reads("world", "robot", "task", "sensor", "expert", "fusion.oracle")
def oracle_turns(
    cfg: DictConfig,
    scenes_dir: str | os.PathLike,
    test_split: str | os.PathLike,
    out_path: str | os.PathLike,
) -> pd.DataFrame:
    """Plan the oracle's turns of a test split's graphs and write them as CSV, atomically.

    Args:
        cfg: the config the split was built with, and ``fusion.oracle.unknown``.
        scenes_dir: the dataset's scene directory.
        test_split: the split's store file.
        out_path: the per-graph CSV (:func:`turns_frame`) to write.
    """
    from giwt.data.store import GraphStore
    from giwt.expert.oracle import known_map_turns
    from giwt.utils import write_text
    from giwt.world import Scene
    from giwt.world.scene import scene_path

    store = GraphStore.load(test_split)
    turns = known_map_turns(cfg, scenes_dir, store)
    index = np.asarray(store.meta["scene_index"], dtype=np.int64)
    task_of = {int(k): Scene.load(scene_path(scenes_dir, int(k))).task for k in np.unique(index)}
    frame = turns_frame(store, turns, np.array([task_of[int(k)] for k in index], dtype=object))
    write_text(out_path, frame.to_csv(index=False))
    return frame


def read_turns(path: str | os.PathLike) -> pd.DataFrame:
    """Read a per-graph oracle CSV, refusing one without the oracle's columns (naming it)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such oracle file")
    frame = pd.read_csv(path, dtype={"task": str})
    missing = [c for c in (*TURN_COLUMNS, *SOURCES) if c not in frame.columns]
    if missing:
        raise ValueError(f"{path}: not an oracle file, it lacks {', '.join(missing)}")
    return frame


def indicators(frame: pd.DataFrame) -> dict[str, np.ndarray]:
    """Per graph, the 0/1 (gains: -1/0/1) value of every statistic in :data:`STATISTICS`."""
    label = frame["label"].to_numpy()
    hit = {s: frame[s].to_numpy() == label for s in SOURCES}
    out = {f"agree_{s}": hit[s].astype(np.float64) for s in SOURCES}
    for s in FUSED:
        out[f"gain_{s}"] = hit[s].astype(np.float64) - hit["own"]
        out[f"flip_{s}"] = (frame[s].to_numpy() != frame["own"].to_numpy()).astype(np.float64)
        out[f"flip_{s}_right"] = (hit[s] & ~hit["own"]).astype(np.float64)
        out[f"flip_{s}_wrong"] = (~hit[s] & hit["own"]).astype(np.float64)
    return out


def group_row(frame: pd.DataFrame, n_boot: int, seed: int) -> dict:
    """Counts and every statistic with its map-bootstrap interval for one group of graphs.

    ``frame`` holds the per-graph rows of the group with a ``map`` column (maps of
    different datasets are different maps). A group with no graphs gets NaN statistics,
    one with fewer than :data:`MIN_MAPS` maps no interval.
    """
    from giwt.stats import ratio_intervals

    row = {
        "graphs": len(frame),
        "maps": int(frame["map"].nunique()),
        "with_neighbours": int((frame["neighbour_count"] > 0).sum()),
        **{f"unreachable_{s}": int((frame[s] == UNREACHABLE).sum()) for s in SOURCES},
    }
    if len(frame) == 0:
        return row | {f"{s}{e}": np.nan for s in STATISTICS for e in ("", "_lo", "_hi")}
    values = indicators(frame)
    maps, where = np.unique(frame["map"].to_numpy(), return_inverse=True)
    count = np.bincount(where, minlength=len(maps)).astype(np.float64)
    num = np.stack([np.bincount(where, values[s], minlength=len(maps)) for s in STATISTICS])
    den = np.broadcast_to(count, num.shape)
    if len(maps) < MIN_MAPS:
        shares = num.sum(axis=1) / count.sum()
        return row | {
            f"{s}{e}": (v if e == "" else np.nan)
            for s, v in zip(STATISTICS, shares, strict=True)
            for e in ("", "_lo", "_hi")
        }
    cis = ratio_intervals(num, den, n_boot=n_boot, seed=seed)
    for s, ci in zip(STATISTICS, cis, strict=True):
        row |= {s: ci.estimate, f"{s}_lo": ci.lo, f"{s}_hi": ci.hi}
    return row


def oracle_table(
    frames: Mapping[str, pd.DataFrame],
    unknown: str = "free",
    profile: str = "",
    n_boot: int = 1000,
    seed: int = 0,
) -> tuple[pd.DataFrame, str]:
    """The fusion-oracle table from per-graph frames (:func:`turns_frame`), per dataset and
    per task with its datasets pooled.

    Args:
        frames: dataset -> its per-graph oracle frame.
        unknown: how unseen cells were read (``fusion.oracle.unknown``), for the caption.
        profile: the profile named in the caption.
        n_boot: bootstrap draws (``report.bootstrap``).
        seed: resampling seed (the root ``seed``); every group resamples with it.

    Returns:
        The CSV frame (one row per dataset, then per task ``task I``, ``task II``) and the
        LaTeX table.
    """
    from giwt.report.tables import dataset_column, dataset_order, format_interval, latex_table

    datasets = sorted(frames, key=dataset_order)
    pooled = pd.concat(
        [
            frames[d].assign(dataset=d, map=frames[d]["scene_index"].map(f"{d}:{{}}".format))
            for d in datasets
        ],
        ignore_index=True,
    )
    groups = {d: ("dataset", pooled[pooled["dataset"] == d]) for d in datasets}
    for task in sorted(set(pooled["task"].dropna())):
        groups[f"task {task}"] = ("task", pooled[pooled["task"] == task])
    rows = {
        name: {"kind": kind, **group_row(g, n_boot, seed)} for name, (kind, g) in groups.items()
    }
    frame = pd.DataFrame.from_dict(rows, orient="index")
    frame.index.name = "group"
    columns = {
        name: dataset_column(name) if kind == "dataset" else name.split(" ", 1)[1]
        for name, (kind, _) in groups.items()
    }
    counts = ["test graphs", "with neighbours", "maps", "unreachable (own/neighbours/team)"]
    cells = pd.DataFrame("--", index=[*counts, *_ROW_LABELS.values()], columns=columns.values())
    for name, col in columns.items():
        r = rows[name]
        cells.loc["test graphs", col] = str(r["graphs"])
        cells.loc["with neighbours", col] = str(r["with_neighbours"])
        cells.loc["maps", col] = str(r["maps"])
        cells.loc[counts[3], col] = "/".join(str(r[f"unreachable_{s}"]) for s in SOURCES)
        for s, text in _ROW_LABELS.items():
            fmt = "+.3f" if s.startswith("gain") else ".3f"
            if np.isnan(r[s]):
                continue
            cells.loc[text, col] = (
                format_interval(r[s], r[f"{s}_lo"], r[f"{s}_hi"], fmt)
                if not np.isnan(r[f"{s}_lo"])
                else f"{r[s]:{fmt}}"
            )
    caption = (
        f"How much there is to fuse (profile {profile or 'unknown'}): the expert's A* turn "
        "planned on the map known from the deciding robot's own scan, from it and its "
        "graph neighbours, and from the whole team, against the label; unseen cells read "
        f"as {unknown}, an unreachable goal counted as a miss. Per dataset and per task "
        "(datasets pooled): agreement, the paired gains over the own scan and the share "
        "of decisions fusion flips, to the label or away from it, with 95\\% bootstrap "
        f"intervals over maps (none for fewer than {MIN_MAPS} maps)."
    )
    none = pd.DataFrame(False, index=cells.index, columns=cells.columns)
    return frame, latex_table(cells, none, caption, "table:fusion_oracle")


@reads("fusion.oracle.unknown", "profile", "report.bootstrap", "seed")
def fusion_oracle(
    turn_files: Mapping[str, str | os.PathLike],
    unknown: str = "free",
    profile: str = "",
    n_boot: int = 1000,
    seed: int = 0,
) -> tuple[pd.DataFrame, str]:
    """:func:`oracle_table` from the per-dataset oracle files (:func:`oracle_turns`).

    Args:
        turn_files: dataset -> its per-graph oracle CSV.
        unknown: ``fusion.oracle.unknown``, for the caption.
        profile: the profile named in the caption.
        n_boot: bootstrap draws (``report.bootstrap``).
        seed: resampling seed (the root ``seed``).
    """
    frames = {d: read_turns(f) for d, f in turn_files.items()}
    return oracle_table(frames, unknown=unknown, profile=profile, n_boot=n_boot, seed=seed)
