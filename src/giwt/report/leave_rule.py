"""The fixed-turn policies under the paper's leave rule alone beside ours, on the same maps.

Our planner leaves an obstacle when the paper's condition holds (the goal on the free
side, its direction safe) and it is also closer to the goal than where it met the
obstacle (``planner.leave_rule=distbug``; docs/design.md#planner-and-rollouts). That
condition keeps a robot from circling in a trap, and it can also hold a robot on a
boundary that the paper's rule would have left. This table measures what it costs: each
policy of ``fusion.leave_rule.policies`` rolled out on the evaluation maps with
``planner.leave_rule=paper``, against its rollouts of Table II.
"""

from __future__ import annotations

import os
from collections.abc import Iterable

import numpy as np
import pandas as pd

from giwt.config import reads
from giwt.registry import labels
from giwt.report.rollouts import lengths_by_scene
from giwt.report.tables import format_interval, latex_table
from giwt.sim.evaluate import read_episodes
from giwt.stats import apl_reduction_interval, ratio_intervals


def _moving(g: pd.DataFrame) -> pd.DataFrame:
    """Task I moves the observed robot only (its teammates stand as sensors): its episode's
    own length and arrival become the one moving robot of the map."""
    if g.task.iloc[0] != "I":
        return g
    return g.assign(
        moving_lengths=[[float(x)] for x in g.path_length],
        moving_reached=[[bool(x)] for x in g.reached],
    )


def _paired(ours: pd.DataFrame, paper: pd.DataFrame, where: str):
    """The (maps, robots) path lengths of one task and policy under both rules: every
    robot in Task II, the observed one in Task I."""
    ours, paper = _moving(ours), _moving(paper)
    robots = int(max(ours.moving_lengths.map(len).max(), paper.moving_lengths.map(len).max()))
    a, b = lengths_by_scene(ours, robots), lengths_by_scene(paper, robots)
    if not (np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])):
        unshared = sorted(set(a[0].tolist()) ^ set(b[0].tolist()))
        raise ValueError(
            f"leave_rule: {where}: the two rules' rollouts are not on the same maps and "
            f"robots (scenes only in one: {unshared})"
        )
    return a[1], a[2], b[2]


def leave_rule_row(ours: pd.DataFrame, paper: pd.DataFrame, n_boot: int, seed: int) -> dict:
    """SR and APL (over the robots each rule brings home) under both rules, with intervals
    that resample maps, and the APL reduction of the paper's rule on the robots both bring
    home (positive: the paper's rule is shorter)."""
    task, policy = ours.task.iloc[0], ours.policy.iloc[0]
    sizes, mine, theirs = _paired(ours, paper, f"task {task}, policy {policy}")
    home = [np.isfinite(x) for x in (mine, theirs)]
    num = np.vstack([h.sum(axis=1) for h in home] + [np.nansum(x, axis=1) for x in (mine, theirs)])
    den = np.vstack([sizes, sizes] + [h.sum(axis=1) for h in home])
    sr_ours, sr_paper, apl_ours, apl_paper = ratio_intervals(num, den, n_boot=n_boot, seed=seed)
    row = {"task": task, "policy": policy, "maps": len(sizes), "robots": int(sizes.sum())}
    for name, ci in (
        ("sr_distbug", sr_ours),
        ("sr_paper", sr_paper),
        ("apl_distbug", apl_ours),
        ("apl_paper", apl_paper),
    ):
        row.update({name: ci.estimate, f"{name}_lo": ci.lo, f"{name}_hi": ci.hi})
    both = home[0] & home[1]
    row["paired_robots"] = int(both.sum())
    red = apl_reduction_interval(theirs, mine, n_boot=n_boot, seed=seed) if both.any() else None
    row.update(
        {
            "apl_common_distbug": float(mine[both].mean()) if both.any() else np.nan,
            "apl_common_paper": float(theirs[both].mean()) if both.any() else np.nan,
            "apl_reduction": red.estimate if red else np.nan,
            "apl_reduction_lo": red.lo if red else np.nan,
            "apl_reduction_hi": red.hi if red else np.nan,
        }
    )
    return row


@reads("profile", "report.bootstrap", "seed")
def leave_rule_table(
    ours_files: Iterable[str | os.PathLike],
    paper_files: Iterable[str | os.PathLike],
    profile: str = "",
    n_boot: int = 1000,
    seed: int = 0,
) -> tuple[pd.DataFrame, str]:
    """One row per task and policy of the paper-rule rollouts, beside the same policy's
    rollouts under ours (Table II's), paired by map and robot.

    Raises:
        ValueError: a policy rolled out under the paper's rule without its rollouts under
            ours, or on other maps or robots.
    """
    ours, paper = read_episodes(ours_files), read_episodes(paper_files)
    rows = []
    for (task, policy), g in paper.groupby(["task", "policy"], sort=False):
        mine = ours[(ours.task == task) & (ours.policy == policy)]
        if mine.empty:
            raise ValueError(f"leave_rule: no rollouts of {policy} in task {task} under our rule")
        rows.append(leave_rule_row(mine, g, n_boot, seed))
    frame = pd.DataFrame(rows).sort_values(["task", "policy"], kind="stable", ignore_index=True)
    return frame, _latex(frame, profile)


def _latex(frame: pd.DataFrame, profile: str) -> str:
    """Rows: task and policy; columns: SR and APL under each rule, and the reduction."""
    name = labels()
    cols = {
        "SR, ours": ("sr_distbug", ".3f"),
        "SR, paper's": ("sr_paper", ".3f"),
        "APL [m], ours": ("apl_distbug", ".2f"),
        "APL [m], paper's": ("apl_paper", ".2f"),
        "APL reduction": ("apl_reduction", "+.3f"),
    }
    index = [f"Task {r.task}, {name.get(r.policy, r.policy)}" for r in frame.itertuples()]
    cells = pd.DataFrame("--", index=index, columns=list(cols), dtype=object)
    for label, r in zip(index, frame.to_dict("records"), strict=True):
        for col, (key, fmt) in cols.items():
            cells.loc[label, col] = format_interval(r[key], r[f"{key}_lo"], r[f"{key}_hi"], fmt)
    caption = (
        f"The fixed-turn policies under our leave rule (the paper's condition and a distance "
        f"condition) and under the paper's condition alone, on the same evaluation maps "
        f"(profile {profile or 'unknown'}): success rate, APL over the robots each rule "
        f"brings home, and the paper rule's APL reduction on the robots both bring home; "
        f"95\\% intervals that resample maps."
    )
    none = pd.DataFrame(False, index=cells.index, columns=cells.columns)
    return latex_table(cells, none, caption, "table:leave_rule")
