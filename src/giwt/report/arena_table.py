"""Table IV: APL per arena map and per policy, the simulated physical test.

See docs/design.md#experiments-and-outputs.

Each map's APL is the mean path length of its robots that reached their goals (as in
Table III). The average row is the mean over maps, with a 95 % percentile bootstrap
interval over maps from :func:`giwt.sim.evaluate.policy_metrics`, fed one record per map
so that the map is the resampled unit, and called per policy with one seed so that every
policy resamples the same maps. A last row gives the share of robots that arrived,
since an APL over arrivals alone could flatter a policy that strands robots.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig

from giwt.config import reads
from giwt.registry import labels
from giwt.report.tables import best_mask, format_interval, latex_table, write_table

#: Rows after the per-map ones.
AVERAGE, ARRIVED = "average", "arrived"


def map_records(episodes: pd.DataFrame) -> pd.DataFrame:
    """One record per (policy, map) in the episode schema of ``policy_metrics``.

    ``path_length`` is the map's APL over the robots that arrived, ``reached`` whether
    any did; ``arrived`` and ``robots`` count them. Decisions of every robot are kept.

    Raises:
        ValueError: a record without the per-robot fields of an all-moving episode.
    """
    missing = {"policy", "scene", "moving_reached", "moving_lengths"} - set(episodes.columns)
    if missing:
        raise ValueError(f"arena episodes lack field(s) {sorted(missing)}")
    rows = []
    for e in episodes.itertuples(index=False):
        ok = [
            float(length) for length, r in zip(e.moving_lengths, e.moving_reached, strict=True) if r
        ]
        rows.append(
            {
                "task": "arena",
                "policy": e.policy,
                "scene": int(e.scene),
                "map_type": getattr(e, "map_type", ""),
                "seed": getattr(e, "seed", -1),
                "reached": bool(ok),
                "path_length": float(np.mean(ok)) if ok else np.nan,
                "arrived": len(ok),
                "robots": len(e.moving_reached),
                "decisions": list(getattr(e, "decisions", [])),
                "collisions": int(getattr(e, "collisions", 0)),
            }
        )
    return pd.DataFrame(rows)


def table4(
    episodes: pd.DataFrame, policies: Sequence[str], n_boot: int, seed: int, profile: str = ""
) -> tuple[pd.DataFrame, str]:
    """Table IV: APL [m] per arena map and policy, the mean with its 95 % interval.

    Args:
        episodes: the arena rollout records (:func:`giwt.sim.arena.run_arena`).
        policies: the columns, in order (``arena.policies``); each must have records.
        n_boot: bootstrap resamples.
        seed: bootstrap seed (the same for every policy).
        profile: the scale profile, named in the caption.

    Returns:
        The CSV frame (rows: maps 1..n, average, its ci_lo and ci_hi, the arrived share;
        columns: policy labels) and the LaTeX table.
    """
    from giwt.sim.evaluate import policy_metrics

    recs = map_records(episodes)
    absent = [p for p in policies if p not in set(recs.policy)]
    if absent:
        raise ValueError(f"table4: no arena episodes of policy(ies) {absent}")
    recs = recs[recs.policy.isin(policies)]
    scenes = sorted(set(recs.scene))
    cols = [labels().get(p, p) for p in policies]
    apl = recs.pivot(index="scene", columns="policy", values="path_length").reindex(
        index=scenes, columns=list(policies)
    )
    apl.index = [str(k + 1) for k in range(len(scenes))]
    apl.columns = cols
    # one call per policy with the same seed: every policy resamples the same maps
    recs = recs.sort_values(["policy", "scene"]).reset_index(drop=True)
    metrics = pd.concat(
        [policy_metrics(recs[recs.policy == p], n_boot=n_boot, seed=seed) for p in policies]
    ).set_index("policy")
    frame = apl.copy()
    frame.loc[AVERAGE] = [metrics.loc[p, "apl"] for p in policies]
    frame.loc["ci_lo"] = [metrics.loc[p, "apl_lo"] for p in policies]
    frame.loc["ci_hi"] = [metrics.loc[p, "apl_hi"] for p in policies]
    share = recs.groupby("policy")[["arrived", "robots"]].sum()
    frame.loc[ARRIVED] = [share.loc[p, "arrived"] / share.loc[p, "robots"] for p in policies]
    frame.index.name = "map"

    cells = apl.map(lambda v: "--" if np.isnan(v) else f"{v:.2f}").astype(object)
    cells.loc[AVERAGE] = [
        format_interval(
            metrics.loc[p, "apl"], metrics.loc[p, "apl_lo"], metrics.loc[p, "apl_hi"], ".2f"
        )
        for p in policies
    ]
    cells.loc[ARRIVED] = [
        f"{int(share.loc[p, 'arrived'])}/{int(share.loc[p, 'robots'])}" for p in policies
    ]
    shown = pd.concat([apl, frame.loc[[AVERAGE]]])
    bold = best_mask(shown, higher_is_better=False, axis=1)
    bold.loc[ARRIVED] = False
    robots = int(recs.groupby("scene").robots.first().max())
    caption = (
        f"Average path length [m] of {robots} robots crossing the arena on "
        f"{len(scenes)} maps (simulated analogue of the physical test; profile "
        f"{profile or 'unknown'}; 95\\% bootstrap interval over maps in brackets; "
        "last row: robots that arrived)."
    )
    return frame, latex_table(
        cells, bold.reindex(cells.index), caption, "table:physical_test_arena"
    )


@reads("arena.policies", "report.bootstrap", "seed", "profile")
def write_table4(
    cfg: DictConfig, episode_files: Iterable[str | os.PathLike], tex_path: str | os.PathLike
) -> pd.DataFrame:
    """Read the arena episode files and write ``table4_arena.tex`` with its CSV beside it."""
    from giwt.sim.evaluate import read_episodes

    frame, tex = table4(
        read_episodes(episode_files),
        list(cfg.arena.policies),
        int(cfg.report.bootstrap),
        int(cfg.seed),
        str(cfg.profile),
    )
    write_table(Path(tex_path), frame, tex)
    return frame
