"""The verdicts of the results document come from the tables' numbers."""

from __future__ import annotations

import math

import pandas as pd

from giwt.report.verdicts import (
    agreement_verdict,
    exclusion_sentence,
    fusion_rollout_sentence,
    fusion_verdict,
    gap_verdict,
    least_excluded,
    paper_gain,
    verdict_paragraphs,
)


def _paired():
    rows = [
        ("giwt", "ds1", -0.10, -0.15, -0.05),
        ("giwt", "ds4", -0.02, -0.05, 0.01),
        ("giwt_best", "ds1", 0.04, 0.01, 0.07),
        ("giwt_best", "ds4", 0.00, -0.02, 0.02),
        ("sage", "ds1", 0.5, 0.4, 0.6),
    ]
    return pd.DataFrame(rows, columns=["model", "dataset", "diff_mean", "ci_lo", "ci_hi"])


def _table2():
    nan = math.nan
    rows = [  # task, policy, acc, offline, apl_red (lo, hi), gap (lo, hi)
        ("I", "left", nan, nan, nan, nan, nan, nan, nan, nan),
        ("I", "giwt_best", 0.70, 0.80, 0.10, 0.05, 0.15, 0.50, 0.30, 0.70),
        ("I", "giwt_best_planner", 0.78, 0.80, 0.12, 0.06, 0.18, 0.60, 0.40, 0.80),
        ("I", "astar", 1.0, nan, 0.2, 0.15, 0.25, 1.0, 1.0, 1.0),
        ("II", "giwt_best", 0.60, 0.75, 0.05, 0.00, 0.10, 0.25, 0.00, 0.50),
    ]
    cols = [
        "task",
        "policy",
        "acc",
        "offline_acc",
        "apl_red",
        "apl_red_lo",
        "apl_red_hi",
        "gap_closed",
        "gap_closed_lo",
        "gap_closed_hi",
    ]
    return pd.DataFrame(rows, columns=cols)


def test_fusion_counts_only_intervals_that_exclude_zero():
    text = fusion_verdict(_paired())
    assert "On some datasets, yes." in text
    published, best = text.split("GIWT (best on val) minus CNN")
    assert "beats CNN on 0 of 2 datasets, is worse on 1" in published
    assert "beats CNN on 1 of 2 datasets, is worse on 0" in best
    assert "1: +0.040 [+0.010, +0.070]" in best
    assert "GraphSAGE" not in text  # only the GIWT rows answer the fusion question


def test_fusion_negative_verdict():
    paired = _paired()
    paired.loc[paired.model == "giwt_best", ["ci_lo", "ci_hi"]] = [[-0.01, 0.05], [-0.02, 0.02]]
    assert "Not on any dataset" in fusion_verdict(paired)


class TestExcludedGains:
    """The verdict states which gains over CNN the paired intervals exclude."""

    PAPER = {
        "cnn": {"ds1": 0.755, "ds4": 0.772},
        "giwt": {"ds1": 0.809, "ds4": 0.821},
        "gat": {"ds1": 0.787},
    }

    def test_paper_gain_is_giwt_minus_cnn(self):
        assert paper_gain(self.PAPER) == {"ds1": 0.054, "ds4": 0.049}
        assert paper_gain({"cnn": {"ds1": 0.7}}) == {}

    def test_least_excluded_lies_strictly_above_the_upper_end(self):
        assert least_excluded(0.0221) == 0.023
        assert least_excluded(0.022) == 0.023  # 0.022 itself is inside the interval
        assert least_excluded(-0.05) == -0.049
        assert least_excluded(0.0) == 0.001

    def test_counts_the_datasets_where_the_papers_gain_is_above_the_interval(self):
        # giwt: upper ends -0.05 and 0.01, both below the paper's 0.054 and 0.049;
        # giwt_best: 0.07 on ds1 (the paper's 0.054 is inside), 0.02 on ds4 (excluded)
        text = exclusion_sentence(_paired(), paper_gain(self.PAPER))
        assert "1: +0.054; 4: +0.049" in text
        published, best = text.split("For GIWT (best on val)")
        assert "a gain over CNN of +0.011 or more is excluded on all 2 datasets" in published
        assert "the paper's own gain is excluded on 2 of 2" in published
        assert "a gain over CNN of +0.071 or more is excluded on all 2 datasets" in best
        assert "the paper's own gain is excluded on 1 of 2" in best

    def test_without_the_papers_table_only_the_common_bound(self):
        text = exclusion_sentence(_paired(), {})
        assert "paper" not in text and "+0.071 or more is excluded" in text

    def test_in_the_fusion_verdict(self):
        assert "own gain is excluded on 1 of 2" in fusion_verdict(
            _paired(), gains=paper_gain(self.PAPER)
        )


def test_agreement_lists_the_gaps_and_what_is_within_tolerance():
    text = agreement_verdict(_table2())
    assert "GIWT (best on val) 0.800 offline against 0.700 in rollouts (gap +0.100)" in text
    within = "Within 0.03 of offline accuracy: GIWT (best on val), planner key points (Task I)."
    assert within in text
    assert "A*" not in text  # the oracle has no offline accuracy


def test_gap_reports_the_designated_policy_and_the_top_one():
    text = gap_verdict(_table2())
    assert "GIWT (best on val) closes 50\\% [30\\%, 70\\%] of the gap" in text
    assert "most any learned policy closes is 60\\% [40\\%, 80\\%]" in text
    assert "the paper's GIWT closes 62\\%" in text and "70\\%" in text


def _with_own_view(table2):
    """Table II with the own-view columns: GIWT worse than CNN in Task I, level in II."""
    nan = math.nan
    own = {
        ("I", "giwt_best"): ("cnn", -0.05, -0.09, -0.01),
        ("I", "giwt_best_planner"): ("cnn_planner", 0.02, -0.01, 0.05),
        ("II", "giwt_best"): ("cnn", 0.01, -0.02, 0.04),
    }
    cols = ["own_view", "apl_red_vs_own", "apl_red_vs_own_lo", "apl_red_vs_own_hi"]
    extra = [
        own.get((t, p), ("", nan, nan, nan))
        for t, p in zip(table2.task, table2.policy, strict=True)
    ]
    return pd.concat([table2, pd.DataFrame(extra, columns=cols)], axis=1)


def test_fusion_in_rollouts_pairs_each_giwt_policy_with_its_cnn():
    text = fusion_rollout_sentence(_with_own_view(_table2()))
    task1, task2 = text.split("Task II:")
    assert "GIWT (best on val) against CNN $-$5.0\\% [$-$9.0\\%, $-$1.0\\%] (worse)" in task1
    assert (
        "GIWT (best on val), planner key points against CNN, planner key points "
        "+2.0\\% [$-$1.0\\%, +5.0\\%] (indistinguishable)"
    ) in task1
    assert "+1.0\\% [$-$2.0\\%, +4.0\\%] (indistinguishable)" in task2
    assert text in fusion_verdict(_paired(), _with_own_view(_table2()))
    assert fusion_rollout_sentence(_table2()) == ""  # a CSV written before the column


def test_paragraphs_from_csv_files(tmp_path):
    _paired().to_csv(tmp_path / "paired.csv", index=False)
    _table2().to_csv(tmp_path / "t2.csv", index=False)
    paragraphs = verdict_paragraphs(tmp_path / "paired.csv", tmp_path / "t2.csv")
    assert len(paragraphs) == 3 and all(p.startswith("\\textbf{") for p in paragraphs)
