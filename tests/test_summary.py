"""The run summary: Markdown tables, job times from benchmark files, provenance."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from giwt.report.summary import (
    NO_GIT,
    SummaryError,
    benchmark_regexes,
    cpu_flags,
    job_times,
    latex_to_markdown,
    markdown_table,
    read_table,
    rule_of,
    write_summary,
)
from giwt.tracking import git_state

ROOT = Path(__file__).resolve().parents[1]
#: Start of the hand-built run, a POSIX time [s] (2024-01-01T00:00:00Z).
T0 = 1704067200.0


def _bench(path, seconds, end):
    """A Snakemake benchmark TSV of one job that ran ``seconds`` and ended at ``end``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    rows = "".join(f"{s}\t0:00:00\t1.0\t2.0\n" for s in seconds)
    path.write_text("s\th:m:s\tmax_rss\tmax_vms\n" + rows)
    os.utime(path, (end, end))


def _patterns(bench):
    """Benchmark regexes of three rules, as Snakemake builds them from the paths."""
    root = bench.as_posix()
    return {
        "rollout": rf"{root}/eval/(?P<task>I|II)_(?P<policy>.+)_(?P<shard>[0-9]+)\.tsv$",
        "eval_scenes": rf"{root}/eval/scenes_(?P<task>I|II)\.tsv$",
        "arena_rollout": rf"{root}/arena/(?P<policy>.+)\.tsv$",
        "arena_scenes": rf"{root}/arena/scenes\.tsv$",
        "summary": rf"{root}/report/summary\.tsv$",
    }


class TestJobTimes:
    """Run start, end and wall time and seconds per rule from the benchmark files."""

    def test_exact_times_per_rule(self, tmp_path):
        """Start is the earliest mtime minus s, end the latest mtime; seconds sum by rule."""
        bench = tmp_path / "logs" / "benchmarks"
        _bench(bench / "eval" / "scenes_I.tsv", [10.0], T0 + 10)
        _bench(bench / "eval" / "I_giwt_0.tsv", [30.5], T0 + 50)
        _bench(bench / "eval" / "II_cnn_1.tsv", [20.25], T0 + 40)
        _bench(bench / "arena" / "scenes.tsv", [5.0], T0 + 60)
        _bench(bench / "arena" / "left.tsv", [2.0, 3.0], T0 + 100)  # two repeats
        _bench(bench / "report" / "summary.tsv", [1.0], T0 - 1000)  # an earlier run's
        _bench(bench / "old" / "gone.tsv", [1.0], T0 - 5000)  # a removed rule's
        times = job_times(bench, _patterns(bench), skip=["summary"])
        assert times["start"] == "2024-01-01T00:00:00+00:00"
        assert times["end"] == "2024-01-01T00:01:40+00:00"
        assert times["wall_s"] == 100.0
        assert times["rules"] == {
            "arena_rollout": {"jobs": 1, "seconds": 5.0},
            "arena_scenes": {"jobs": 1, "seconds": 5.0},
            "eval_scenes": {"jobs": 1, "seconds": 10.0},
            "rollout": {"jobs": 2, "seconds": 50.75},
        }
        assert times["jobs"] == 5 and times["job_s"] == 70.75
        assert times["unmatched"] == [(bench / "old" / "gone.tsv").as_posix()]

    def test_the_most_specific_pattern_wins(self, tmp_path):
        """A literal file name beats a wildcard that also matches it."""
        patterns = _patterns(tmp_path)
        assert rule_of(f"{tmp_path.as_posix()}/arena/scenes.tsv", patterns) == "arena_scenes"
        assert rule_of(f"{tmp_path.as_posix()}/arena/giwt.tsv", patterns) == "arena_rollout"
        assert rule_of(f"{tmp_path.as_posix()}/data/x.tsv", patterns) is None

    def test_no_benchmarks(self, tmp_path):
        """Without benchmark files the run has no times and nothing fails."""
        times = job_times(tmp_path / "nothing", {})
        assert times["start"] is None and times["wall_s"] is None and times["rules"] == {}

    def test_a_benchmark_without_seconds_is_named(self, tmp_path):
        """A benchmark TSV without its ``s`` column names the file."""
        path = tmp_path / "arena" / "left.tsv"
        path.parent.mkdir()
        path.write_text("h:m:s\n0:00:01\n")
        with pytest.raises(SummaryError, match="left.tsv"):
            job_times(tmp_path, _patterns(tmp_path))

    def test_regexes_of_rules(self):
        """Rules without a benchmark are left out."""

        class Pattern(str):
            def regex(self):
                import re

                return re.compile("x$")

        class Rule:
            def __init__(self, name, benchmark):
                self.name, self.benchmark = name, benchmark

        assert benchmark_regexes([Rule("a", Pattern("x")), Rule("b", None)]) == {"a": "x$"}


class TestMarkdown:
    """The Markdown table formatter and the verdicts' markup."""

    def test_table_exact_text(self):
        """Numbers right-aligned, floats to 3 decimals, NaN empty, pipes escaped."""
        frame = pd.DataFrame(
            {
                "model": ["giwt", "a|b"],
                "acc": [0.81234, math.nan],
                "ci_lo": [0.5, -0.0001],
                "n": [3, 12],
            }
        )
        assert markdown_table(frame) == (
            "| model |   acc |     ci_lo |   n |\n"
            "| ----- | ----: | --------: | --: |\n"
            "| giwt  | 0.812 |       0.5 |   3 |\n"
            "| a\\|b  |       | -1.00e-04 |  12 |"
        )

    def test_blank_index_header(self, tmp_path):
        """A CSV written with its unnamed index gets a blank header."""
        path = tmp_path / "t.csv"
        pd.DataFrame({"x": [1.0]}, index=["row"]).to_csv(path)
        assert markdown_table(read_table(path)).splitlines()[0] == "|     |   x |"

    def test_latex_markup(self):
        """Bold, percent and minus signs of the verdicts read as Markdown."""
        assert latex_to_markdown("\\textbf{Q?} $-$0.1 closes 50\\%") == "**Q?** -0.1 closes 50%"


class TestBadInput:
    """A missing or malformed CSV names the file."""

    def test_malformed(self, tmp_path):
        """A row with more fields than the header."""
        path = tmp_path / "table2_rollouts.csv"
        path.write_text("a,b\n1,2\n3,4,5,6\n")
        with pytest.raises(SummaryError, match="table2_rollouts.csv is malformed"):
            read_table(path)

    def test_empty_and_missing(self, tmp_path):
        """An empty file and an absent one."""
        (tmp_path / "empty.csv").write_text("")
        with pytest.raises(SummaryError, match="empty.csv is malformed"):
            read_table(tmp_path / "empty.csv")
        with pytest.raises(SummaryError, match="gone.csv is missing"):
            read_table(tmp_path / "gone.csv")


class TestProvenance:
    """Git state and the CPU flags."""

    def test_no_git(self, tmp_path):
        """Outside a repository the commit is unknown and nothing raises."""
        assert git_state(tmp_path) == {"commit": None, "dirty": None}

    def test_git_checkout(self, tmp_path):
        """In a checkout: its commit, and whether the tree is dirty only when asked."""
        git = ["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t"]
        subprocess.run([*git, "init", "-q"], check=True)
        (tmp_path / "a.txt").write_text("a\n")
        subprocess.run([*git, "add", "a.txt"], check=True)
        subprocess.run([*git, "commit", "-q", "-m", "a"], check=True)
        head = subprocess.run(
            [*git, "rev-parse", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
        assert git_state(tmp_path) == {"commit": head, "dirty": False}
        (tmp_path / "a.txt").write_text("b\n")
        assert git_state(tmp_path) == {"commit": head, "dirty": True}
        assert git_state(tmp_path, dirty=False) == {"commit": head, "dirty": None}

    def test_cpu_flags(self):
        """Model name and flags of the first processor of a /proc/cpuinfo text."""
        text = (
            "processor\t: 0\nvendor_id\t: GenuineIntel\n"
            "model name\t: Intel(R) Xeon(R) Platinum 8480+\n"
            "flags\t\t: fpu sse2 avx2 avx512f avx512bw amx_bf16 amx_tile\n\n"
            "processor\t: 1\nmodel name\t: other\nflags\t\t: fpu\n"
        )
        assert cpu_flags(text) == {
            "model": "Intel(R) Xeon(R) Platinum 8480+",
            "avx512": True,
            "amx": True,
        }
        assert cpu_flags("model name : AMD EPYC\nflags : avx2 avx512_bf16\n") == {
            "model": "AMD EPYC",
            "avx512": False,
            "amx": False,
        }
        assert cpu_flags("") == {"model": None, "avx512": False, "amx": False}


def test_write_summary(cfg, tmp_path):
    """The summary holds every table and the verdicts; provenance.json equals its block."""
    paired = tmp_path / "table1_paired.csv"
    pd.DataFrame(
        [("giwt", "ds1", 0.04, 0.01, 0.07)],
        columns=["model", "dataset", "diff_mean", "ci_lo", "ci_hi"],
    ).to_csv(paired, index=False)
    table2 = tmp_path / "table2_rollouts.csv"
    pd.DataFrame(
        [("I", "giwt_best", 0.7, 0.8, 0.1, 0.05, 0.15, 0.5, 0.3, 0.7)],
        columns=[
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
        ],
    ).to_csv(table2, index=False)
    bench = tmp_path / "logs" / "benchmarks"
    _bench(bench / "eval" / "scenes_I.tsv", [4.0], T0 + 4)
    out_md, out_json = tmp_path / "out" / "summary.md", tmp_path / "out" / "provenance.json"
    prov = write_summary(
        cfg,
        [paired, table2],
        verdict_csvs=(paired, table2),
        out_md=out_md,
        out_json=out_json,
        source_dir=tmp_path,
        bench_dir=bench,
        patterns=_patterns(bench),
    )
    text = out_md.read_text()
    assert "### table1_paired" in text and "### table2_rollouts" in text
    assert "| giwt  | ds1     |      0.04 |  0.01 |  0.07 |" in text
    assert "**Does fusing teammates' perception beat the robot's own view?**" in text
    assert "\\textbf" not in text and "\\%" not in text
    assert f"- commit: {NO_GIT}\n" in text and "profile: tiny" in text
    assert "| eval_scenes |    1 |       4 |" in text
    assert json.loads(out_json.read_text()) == prov
    assert prov["run"]["wall_s"] == 4.0 and prov["profile"] == "tiny"
    assert set(prov["versions"]) == {"torch", "torch_geometric", "snakemake"}
    assert prov["machine"]["cores"] == os.cpu_count()


def test_all_ends_with_the_summary(tmp_path, repo_env):
    """A dry run of the default target schedules the summary once, after the paper."""
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "snakemake",
            "-s",
            str(ROOT / "Snakefile"),
            "-d",
            str(tmp_path),
            "-n",
            "--config",
            "profile=tiny",
        ],
        cwd=tmp_path,
        env=repo_env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    stats = out.stdout.split("Job stats:")[1].split("total")[0]
    counts = dict(line.split()[:2] for line in stats.splitlines()[3:] if line.strip())
    assert counts["summary"] == "1", stats
    job = out.stdout.split("rule summary:")[1].split("\n\n")[0]
    assert "results/paper/main.tex" in job and "results/tables/table4_arena.csv" in job
