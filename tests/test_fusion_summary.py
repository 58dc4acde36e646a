"""The fusion study's summary: its verdicts come from the tables' numbers."""

from __future__ import annotations

import re

import pandas as pd
import pytest

from giwt.report.fusion_summary import (
    ablation_verdict,
    fusion_verdicts,
    knn_verdict,
    oracle_verdict,
    plumbing_verdict,
    rcom_verdict,
    split_verdict,
    strata_verdict,
    write_fusion_summary,
)


def _strata() -> pd.DataFrame:
    """Two datasets; giwt_best better on ds1's 3+ stratum only, a stratum without interval."""
    rows = []
    for dataset, sizes in (("ds1", (6, 2, 1, 1)), ("ds4", (2, 4, 3, 1))):
        for stratum, n in zip(("0", "1", "2", "3+"), sizes, strict=True):
            lo, hi = (0.01, 0.09) if (dataset, stratum) == ("ds1", "3+") else (-0.05, 0.04)
            rows.append((dataset, stratum, "count", n, "giwt_best", lo, hi))
        rows.append((dataset, "ahead", "position", 2, "giwt_best", float("nan"), float("nan")))
    cols = ["dataset", "stratum", "kind", "test_graphs", "model", "ci_lo", "ci_hi"]
    frame = pd.DataFrame(rows, columns=cols)
    frame["baseline"] = "cnn"
    return frame


def _ablation() -> pd.DataFrame:
    rows = [
        ("ds1", "giwt_best", -0.02, -0.04, -0.01, 0.00, -0.01, 0.01),
        ("ds4", "giwt_best", 0.01, -0.01, 0.03, -0.03, -0.05, -0.01),
    ]
    cols = [
        "dataset",
        "model",
        "diff_dropped",
        "diff_dropped_lo",
        "diff_dropped_hi",
        "diff_swapped",
        "diff_swapped_lo",
        "diff_swapped_hi",
    ]
    return pd.DataFrame(rows, columns=cols)


class TestVerdicts:
    def test_strata_shares_and_tallies(self):
        text = strata_verdict(_strata())
        # 20 graphs: 8 without neighbours (40 %), 6 with one (30 %), 4 with two, 2 with 3+
        assert "Of the 20 test graphs" in text
        assert "0: 40 %; 1: 30 %; 2: 20 %; 3+: 10 %" in text
        assert "3+: better on 1, worse on 0, indistinguishable on 1 of 2 datasets" in text
        assert "0: better on 0, worse on 0, indistinguishable on 2 of 2" in text
        assert "ahead" not in text  # no interval in that stratum: no claim

    def test_ablation_counts_each_variant(self):
        text = ablation_verdict(_ablation())
        assert "dropped, better on 0, worse on 1, indistinguishable on 1 of 2" in text
        assert "swapped for another graph's, better on 0, worse on 1" in text
        assert "(differences -0.020 to +0.010)" in text

    def test_verdicts_follow_the_tables_and_the_exclusion_comes_first(self):
        paired = pd.DataFrame(
            {
                "model": ["giwt_best"],
                "baseline": ["cnn"],
                "dataset": ["ds1"],
                "ci_hi": [0.02],
            }
        )
        frames = {"t/neighbour_ablation.csv": _ablation(), "t/other.csv": _ablation()}
        out = fusion_verdicts(frames, paired, {"ds1": 0.054})
        assert len(out) == 2  # no verdict for a table it does not know
        assert out[0].startswith("**What Table I excludes.**")
        assert "+0.021 or more is excluded" in out[0]
        assert "own gain is excluded on 1 of 1" in out[0]


def _with_ci(frame: pd.DataFrame, columns, half: float = 0.01) -> pd.DataFrame:
    """Interval columns ``c_lo``, ``c_hi`` at ``c -+ half`` for each column."""
    for c in columns:
        frame[f"{c}_lo"], frame[f"{c}_hi"] = frame[c] - half, frame[c] + half
    return frame


class TestPartVerdicts:
    def test_oracle_reads_the_task_rows(self):
        frame = pd.DataFrame(
            {
                "group": ["ds1", "task I"],
                "kind": ["dataset", "task"],
                "graphs": [20, 49],
                "maps": [2, 6],
                "agree_own": [0.9, 0.918],
                "gain_neighbours": [0.0, 0.02],
                "gain_team": [0.0, 0.04],
                "flip_neighbours_right": [0.0, 0.03],
                "flip_neighbours_wrong": [0.0, 0.01],
            }
        )
        text = oracle_verdict(_with_ci(frame, ["agree_own", "gain_neighbours", "gain_team"]))
        assert "task I (49 test graphs on 6 maps): node 0's own scan 0.918 [0.908, 0.928]" in text
        assert "neighbours' scans +0.020 [+0.010, +0.030]" in text
        assert "to the label 0.030, away from it 0.010" in text
        assert "ds1" not in text  # the per-dataset rows are in the table

    def test_split_pairs_within_each_protocol(self):
        frame = pd.DataFrame(
            {
                "dataset": ["ds4"] * 4,
                "split_by": ["map", "map", "sample", "sample"],
                "model": ["cnn", "giwt_best", "cnn", "giwt_best"],
                "seen_map_share": [0.0, 0.0, 0.8, 0.8],
                "baseline": [None, "cnn", None, "cnn"],
                "diff_mean": [None, -0.01, None, 0.03],
                "diff_lo": [None, -0.04, None, 0.01],
                "diff_hi": [None, 0.02, None, 0.05],
            }
        )
        text = split_verdict(frame)
        assert "ds4 (by sample: 80 % of its test graphs on a training map)" in text
        assert "GIWT (best on val) by map -0.010 [-0.040, +0.020]" in text
        assert "GIWT (best on val) by sample +0.030 [+0.010, +0.050]" in text

    def test_plumbing_says_which_model_reaches_the_threshold(self):
        frame = pd.DataFrame(
            {
                "dataset": ["ds4"] * 4,
                "model": ["cnn", "cnn", "giwt_best", "giwt_best"],
                "seed": ["0", "mean", "0", "mean"],
                "acc": [0.7, 0.7, 0.97, 0.97],
                "threshold": [0.95] * 4,
                "passes": [False, False, True, True],
            }
        )
        text = plumbing_verdict(_with_ci(frame, ["acc"]))
        assert "CNN 0.700 [0.690, 0.710] on ds4 (misses 0.95)" in text
        assert "GIWT (best on val) 0.970 [0.960, 0.980] on ds4 (reaches 0.95)" in text

    def test_rcom_lists_each_curve_by_radius(self):
        frame = pd.DataFrame(
            {
                "pool": ["task2"] * 4,
                "curve": ["giwt_best", "giwt_best", "oracle", "oracle"],
                "r_com": [2.5, 5.0, 2.5, 5.0],
                "mean_neighbours": [2.0, 4.0, 2.0, 4.0],
                "gain": [-0.02, 0.01, 0.03, 0.04],
                "ci_lo": [-0.05, -0.02, 0.01, 0.02],
                "ci_hi": [0.01, 0.04, 0.05, 0.06],
            }
        )
        text = rcom_verdict(frame)
        assert "task2 (mean neighbours 2.0 at 2.5 m, 4.0 at 5 m)" in text
        assert "GIWT (best on val): 2.5 m -0.020 [-0.050, +0.010]; 5 m +0.010" in text
        assert "The oracle (neighbours' scans over node 0's own): 2.5 m +0.030" in text

    def test_knn_by_depth(self):
        frame = pd.DataFrame(
            {
                "stage": ["input", "graph"],
                "depth": ["input", "graph layer"],
                "points": [400, 400],
                "k": [5, 5],
                "acc": [0.7, 0.8],
                "diff_input": [float("nan"), 0.1],
            }
        )
        text = knn_verdict(_with_ci(frame, ["acc", "diff_input"]))
        assert "5-NN accuracy of the label on 400 test graphs' features" in text
        assert "input 0.700 [0.690, 0.710]; graph layer 0.800" in text
        assert "(+0.100 [+0.090, +0.110] against the input)" in text


def test_writes_tables_verdicts_and_provenance(cfg, tmp_path):
    strata = tmp_path / "table1_by_neighbours.csv"
    _strata().to_csv(strata)
    paired = tmp_path / "table1_paired.csv"
    pd.DataFrame(
        {"model": ["giwt_best"], "baseline": ["cnn"], "dataset": ["ds1"], "ci_hi": [0.02]}
    ).to_csv(paired)
    bench = tmp_path / "benchmarks" / "fusion"
    bench.mkdir(parents=True)
    (bench / "table1_by_neighbours.tsv").write_text("s\th:m:s\n12.5\t0:00:12\n")
    md, js = tmp_path / "fusion.md", tmp_path / "fusion_provenance.json"
    prov = write_fusion_summary(
        cfg,
        [strata],
        paired_csv=paired,
        out_md=md,
        out_json=js,
        source_dir=tmp_path,
        bench_dir=tmp_path / "benchmarks",
        patterns={"table1_by_neighbours": re.escape(f"{bench}/table1_by_neighbours.tsv")},
    )
    text = md.read_text()
    assert text.startswith("# Fusion study (tiny profile)")
    assert "### table1_by_neighbours" in text and "**Is there anyone to fuse?**" in text
    assert "## Provenance" in text and js.is_file()
    assert prov["run"]["rules"]["table1_by_neighbours"] == {"jobs": 1, "seconds": 12.5}


def test_a_missing_table_is_named(cfg, tmp_path):
    with pytest.raises(ValueError, match="nothing.csv"):
        write_fusion_summary(
            cfg,
            [tmp_path / "nothing.csv"],
            paired_csv=None,
            out_md=tmp_path / "f.md",
            out_json=tmp_path / "f.json",
            source_dir=tmp_path,
            bench_dir=tmp_path,
            patterns={},
        )
    assert not (tmp_path / "f.md").exists()


def test_markdown_verdicts_become_latex():
    from giwt.report.paper import markdown_to_latex

    assert markdown_to_latex("**Q?** 35 % of r_com & more") == (
        "\\textbf{Q?} 35 \\% of r\\_com \\& more"
    )
    with pytest.raises(ValueError, match="unbalanced"):
        markdown_to_latex("**open")


def test_fusion_document_holds_tables_figures_and_the_summary_verdicts(cfg, tmp_path):
    """results/paper/fusion.tex inputs each table, includes each figure with its caption
    file's text, and states the verdicts that fusion.md states, as LaTeX.
    """
    from giwt.report.entry_points import build_fusion_paper
    from giwt.report.paper import markdown_to_latex

    strata = tmp_path / "tables" / "table1_by_neighbours.csv"
    strata.parent.mkdir()
    _strata().to_csv(strata)
    table = strata.with_suffix(".tex")
    table.write_text("\\begin{table}\\end{table}\n")
    paired = tmp_path / "table1_paired.csv"
    pd.DataFrame(
        {"model": ["giwt_best"], "baseline": ["cnn"], "dataset": ["ds1"], "ci_hi": [0.02]}
    ).to_csv(paired)
    figure, caption = tmp_path / "fusion_vs_rcom.pdf", tmp_path / "fusion_vs_rcom.rst"
    figure.write_bytes(b"%PDF-1.4\n")
    caption.write_text("Gain against r_com, 95 % intervals.\n")
    out = build_fusion_paper(
        cfg,
        [str(table)],
        [(str(figure), str(caption))],
        [str(strata)],
        str(paired),
        tmp_path / "paper" / "fusion.tex",
    )
    text = out.read_text()
    assert "\\input{../tables/table1_by_neighbours.tex}" in text
    assert "Gain against r\\_com, 95 \\% intervals" in text and "../fusion_vs_rcom.pdf" in text
    summary = tmp_path / "fusion.md"
    write_fusion_summary(
        cfg,
        [strata],
        paired_csv=paired,
        out_md=summary,
        out_json=tmp_path / "f.json",
        source_dir=tmp_path,
        bench_dir=tmp_path,
        patterns={},
    )
    verdicts = summary.read_text().split("## Verdicts")[1].split("## Provenance")[0]
    paragraphs = [p for p in verdicts.split("\n\n") if p.strip()]
    assert len(paragraphs) == 2  # the exclusion and the strata
    for paragraph in paragraphs:
        assert markdown_to_latex(paragraph.strip()) in text
