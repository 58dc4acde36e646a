"""The paper's three questions answered from the tables' numbers ("Verdicts").

Every sentence is generated from the CSVs the tables are drawn from, so the text can never
disagree with them: a difference counts as shown only when its 95 % interval excludes 0.
1. Does neighbour fusion (GIWT) beat the robot's own view (CNN), dataset by dataset (and,
   in rollouts, in path length against the CNN trained on the same labels)? Where is the
   paper's own gain (its Table I, GIWT minus CNN) excluded, and which gain is excluded on
   every dataset?
2. Does training on the planner's own key points (and DAgger) close the gap between offline
   test accuracy and key-point agreement in rollouts?
3. How much of the turn-left to A* path-length gap does the best policy close?
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path

import pandas as pd

from giwt.registry import labels, model_policies, policy

#: Rollout agreement within this much of offline accuracy counts as closed.
AGREEMENT_TOLERANCE = 0.03
#: The share of the turn-left to A* APL gap asked of the best policy, and what the
#: paper's GIWT closes (its Table II: Task I 62 %, Task II 70 %).
GAP_TARGET = 0.75
PAPER_GAP = {"I": 0.62, "II": 0.70}
#: The GIWT rows the fusion verdict is about.
FUSION_MODELS = ("giwt", "giwt_best")
#: Table II's CSV columns of a GIWT policy's APL reduction against its own-view CNN.
_OWN_VIEW_COLUMNS = ("apl_red_vs_own", "apl_red_vs_own_lo", "apl_red_vs_own_hi")


def _num(value: float, fmt: str) -> str:
    """A number for LaTeX text (a real minus sign)."""
    return "--" if value is None or math.isnan(value) else format(value, fmt).replace("-", "$-$")


def _interval(row, est: str, lo: str, hi: str, fmt: str) -> str:
    return f"{_num(row[est], fmt)} [{_num(row[lo], fmt)}, {_num(row[hi], fmt)}]"


def _sign(lo: float, hi: float) -> str:
    """What a 95 % interval of a difference shows: better, worse, or no difference."""
    if lo > 0:
        return "better"
    if hi < 0:
        return "worse"
    return "indistinguishable"


def paper_gain(paper_table1: Mapping[str, Mapping[str, float]]) -> dict[str, float]:
    """The paper's GIWT minus CNN per dataset, from its Table I (``report.paper_table1``)."""
    giwt, cnn = paper_table1.get("giwt", {}), paper_table1.get("cnn", {})
    return {d: round(float(giwt[d]) - float(cnn[d]), 6) for d in giwt if d in cnn}


def least_excluded(upper: float) -> float:
    """The smallest 3-decimal gain above ``upper``: a gain that large or more is excluded."""
    return (math.floor(round(upper * 1000, 6)) + 1) / 1000


def exclusion_sentence(paired: pd.DataFrame, gains: Mapping[str, float]) -> str:
    """Which gains the paired intervals exclude: the paper's per dataset, and one for all.

    A gain is excluded on a dataset when the upper end of the 95 % interval of our model
    minus CNN lies below it. ``gains``: the paper's GIWT minus CNN by dataset.
    """
    label = labels()
    parts = []
    for model in FUSION_MODELS:
        rows = paired[paired.model == model]
        if "baseline" in rows:
            rows = rows[rows.baseline == "cnn"]
        if rows.empty:
            continue
        n = len(rows)
        hi = rows.ci_hi.astype(float)
        matched = [r for r in rows.itertuples() if r.dataset in gains]
        text = (
            f"For {label[model]}, a gain over CNN of "
            f"{_num(least_excluded(float(hi.max())), '+.3f')} or more is excluded on all "
            f"{n} datasets"
            if n > 1
            else f"For {label[model]}, a gain over CNN of "
            f"{_num(least_excluded(float(hi.max())), '+.3f')} or more is excluded"
        )
        if matched:
            out = sum(float(r.ci_hi) < gains[r.dataset] for r in matched)
            text += (
                f"; the paper's own gain is excluded on {out} of {len(matched)} "
                "(the upper end of our interval lies below it)"
            )
        parts.append(text + ".")
    if not parts:
        return ""
    head = ""
    if gains:
        shown = "; ".join(
            f"{d.removeprefix('ds')}: {_num(g, '+.3f')}" for d, g in sorted(gains.items())
        )
        head = f"The paper's GIWT minus CNN (its Table I): {shown}. "
    return head + " ".join(parts)


def fusion_verdict(
    paired: pd.DataFrame,
    table2: pd.DataFrame | None = None,
    gains: Mapping[str, float] | None = None,
) -> str:
    """Question 1 from ``table1_paired.csv``: each GIWT row minus CNN, per dataset.

    With ``table2_rollouts.csv`` it adds each GIWT policy's APL against its own-view CNN;
    with the paper's gains (:func:`paper_gain`), the gains that the intervals exclude.
    """
    label = labels()
    parts = []
    for model in FUSION_MODELS:
        rows = paired[paired.model == model]
        if rows.empty:
            continue
        counts = {"better": 0, "worse": 0, "indistinguishable": 0}
        cells = []
        for r in rows.itertuples():
            counts[_sign(r.ci_lo, r.ci_hi)] += 1
            cells.append(
                f"{r.dataset.removeprefix('ds')}: "
                f"{_num(r.diff_mean, '+.3f')} [{_num(r.ci_lo, '+.3f')}, "
                f"{_num(r.ci_hi, '+.3f')}]"
            )
        n = len(rows)
        parts.append(
            f"{label[model]} minus CNN (test accuracy, paired on seeds and test graphs): "
            f"{'; '.join(cells)}. It beats CNN on {counts['better']} of {n} datasets, is worse "
            f"on {counts['worse']}, and the data cannot tell the two apart on "
            f"{counts['indistinguishable']}."
        )
    if not parts:
        return "No GIWT row was paired with CNN."
    best = paired[paired.model.isin(FUSION_MODELS)]
    shown = bool((best.ci_lo > 0).any())
    head = "\\textbf{Does fusing teammates' perception beat the robot's own view?} " + (
        "On some datasets, yes. " if shown else "Not on any dataset at this profile's power. "
    )
    excluded = exclusion_sentence(paired, gains or {})
    rollouts = fusion_rollout_sentence(table2) if table2 is not None else ""
    tail = [t for t in (excluded, rollouts) if t]
    return head + " ".join(parts) + "".join(f" {t}" for t in tail)


def fusion_rollout_sentence(table2: pd.DataFrame) -> str:
    """Each GIWT policy's APL reduction against the CNN on the same labels, paired by map.

    Read from ``apl_red_vs_own`` of ``table2_rollouts.csv``; empty when no such pair was
    rolled out (or the CSV predates the column).
    """
    if "apl_red_vs_own" not in table2:
        return ""
    label = labels()
    rows = table2[
        table2.policy.map(lambda p: p in label and policy(p).model in FUSION_MODELS)
        & table2.apl_red_vs_own.notna()
    ]
    parts = []
    for task in ("I", "II"):
        cells = [
            f"{label[r.policy]} against {label[r.own_view]} "
            f"{_interval(r._asdict(), *_OWN_VIEW_COLUMNS, '+.1%')}"
            f" ({_sign(r.apl_red_vs_own_lo, r.apl_red_vs_own_hi)})"
            for r in rows[rows.task == task].itertuples()
        ]
        if cells:
            parts.append(f"Task {task}: " + "; ".join(cells) + ".")
    if not parts:
        return ""
    return (
        "In rollouts, the relative APL reduction of each GIWT policy against the CNN "
        "trained on the same labels, paired by map (positive: fusion shortens the "
        "paths): " + " ".join(parts)
    ).replace("%", "\\%")


def agreement_verdict(table2: pd.DataFrame) -> str:
    """Question 2 from ``table2_rollouts.csv``: offline accuracy minus rollout agreement of
    each model policy, the snapshot-trained ones beside planner-key-point and DAgger ones.
    """
    label = labels()
    rows = table2[table2.policy.isin(model_policies()) & table2.offline_acc.notna()]
    if rows.empty:
        return "No model policy was rolled out."
    parts = []
    for task in ("I", "II"):
        cells = []
        for r in rows[rows.task == task].itertuples():
            gap = r.offline_acc - r.acc
            cells.append(
                f"{label[r.policy]} {_num(r.offline_acc, '.3f')} offline against "
                f"{_num(r.acc, '.3f')} in rollouts (gap {_num(gap, '+.3f')})"
            )
        if cells:
            parts.append(f"Task {task}: " + "; ".join(cells) + ".")
    gaps = rows.offline_acc - rows.acc  # NaN where a task had no key-point decision
    by_source = {}
    for r, g in zip(rows.itertuples(), gaps, strict=True):
        if not math.isnan(g):
            by_source.setdefault(policy(r.policy).source, []).append(abs(g))
    summary = (
        "; ".join(
            f"{source} data: mean |gap| {_num(sum(v) / len(v), '.3f')}"
            for source, v in by_source.items()
        )
        or "no gap measured"
    )
    closed = [
        label[r.policy] + f" (Task {r.task})"
        for r, g in zip(rows.itertuples(), gaps, strict=True)
        if abs(g) <= AGREEMENT_TOLERANCE
    ]
    return (
        "\\textbf{Do planner key points and DAgger close the gap between offline accuracy "
        "and rollout agreement?} " + " ".join(parts) + f" By label source, {summary}. "
        f"Within {AGREEMENT_TOLERANCE:.2f} of offline accuracy: "
        f"{', '.join(closed) if closed else 'none'}."
    )


def gap_verdict(table2: pd.DataFrame, designated: str = "giwt_best") -> str:
    """Question 3 from ``table2_rollouts.csv``: the share of the turn-left to A* APL gap that
    the val-chosen GIWT closes, and the largest share any learned policy closes (that one is
    picked on the evaluation maps, so it is optimistic).
    """
    label = labels()
    parts = []
    for task in ("I", "II"):
        rows = table2[
            (table2.task == task) & table2.policy.isin(model_policies()) & table2.gap_closed.notna()
        ]
        if rows.empty:
            continue
        text = f"Task {task}:"
        own = rows[rows.policy == designated]
        if not own.empty:
            r = own.iloc[0]
            text += (
                f" {label[designated]} closes "
                f"{_interval(r, 'gap_closed', 'gap_closed_lo', 'gap_closed_hi', '.0%')} "
                f"of the gap (APL reduction against turn-left "
                f"{_interval(r, 'apl_red', 'apl_red_lo', 'apl_red_hi', '.1%')});"
            )
        top = rows.loc[rows.gap_closed.idxmax()]
        text += (
            f" the most any learned policy closes is "
            f"{_interval(top, 'gap_closed', 'gap_closed_lo', 'gap_closed_hi', '.0%')} "
            f"({label[top.policy]}, picked on these maps). The target is "
            f"{GAP_TARGET:.0%}; the paper's GIWT closes {PAPER_GAP[task]:.0%}."
        )
        parts.append(text.replace("%", "\\%"))
    if not parts:
        return "No policy has a paired gap (turn-left and A* must both be rolled out)."
    return (
        "\\textbf{How much of the turn-left to A* path-length gap does the best policy "
        "close?} Paired on the same maps, 95\\% bootstrap over maps. " + " ".join(parts)
    )


def verdict_paragraphs(
    paired_csv: str | os.PathLike,
    table2_csv: str | os.PathLike,
    paper_table1: Mapping[str, Mapping[str, float]] | None = None,
) -> list[str]:
    """The three verdicts as LaTeX paragraphs, from the two tables' CSVs (and the paper's
    Table I, ``report.paper_table1``, for the gains excluded)."""
    paired = pd.read_csv(Path(paired_csv))
    table2 = pd.read_csv(Path(table2_csv))
    gains = paper_gain(paper_table1) if paper_table1 else None
    return [
        fusion_verdict(paired, table2, gains),
        agreement_verdict(table2),
        gap_verdict(table2),
    ]
