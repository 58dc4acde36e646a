"""The README's results excerpt: generated from the summary its marker names, and current."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from giwt.report.readme import (
    ExcerptError,
    config_gains,
    readme_excerpt,
    readme_source,
    render_readme,
    summary_commit,
    update_readme,
)

ROOT = Path(__file__).resolve().parents[1]

_TABLE2 = [
    "task policy acc acc_lo acc_hi apl apl_lo apl_hi sr sr_lo sr_hi"
    " gap_closed gap_closed_lo gap_closed_hi",
    "- - -: -: -: -: -: -: -: -: -: -: -: -:",
    "I left 0.6 0.5 0.7 15 12 18 1 1 1 . . .",
    "I random 0.5 0.4 0.6 19 14 24 1 1 1 -1.4 -9.9 0.1",
    "I giwt 0.7 0.6 0.8 16 12 21 1 1 1 -0.4 -8.5 0.95",
]
#: A Markdown table from rows of space-separated cells (``.``: an empty cell).
TABLE2 = "\n".join(
    "| " + " | ".join("" if c == "." else c for c in row.split()) + " |" for row in _TABLE2
)

SUMMARY = """# Run summary (tiny profile)

## Tables

### table1_accuracy

From `results/tables/table1_accuracy.csv`.

|     | model | dataset | test_acc_mean | ci_lo | ci_hi |
| --: | ----- | ------- | ------------: | ----: | ----: |
|   0 | cnn   | ds1     |         0.816 | 0.761 | 0.866 |
|   1 | cnn   | ds4     |           0.5 |   0.4 |   0.6 |
|   2 | giwt  | ds1     |           0.7 |   0.6 |   0.8 |

### table2_rollouts

From `results/tables/table2_rollouts.csv`.

{table2}
### fov_sweep

| a |
| - |
| 1 |

## Verdicts

**Does fusion help?** No.

## Provenance

- commit: 0123456789abcdef0123456789abcdef01234567 (clean tree)
- profile: tiny; config digest 592e9b0b2c947735
- machine: AMD EPYC, 2 logical cores, AVX-512 no, AMX no; GPU: none
- versions: torch 2.13.0+cpu
- run: 2026-12-22T02:00:26+00:00 to 2026-12-22T02:32:25+00:00, wall 1919.24 s, 142 jobs, {job_s}
""".format(table2=TABLE2, job_s="3816.35 job seconds")


class TestExcerpt:
    def test_tables_verdicts_and_provenance(self):
        text = readme_excerpt(SUMMARY, "docs/results/x.md")
        assert "| cnn | 0.816 [0.761, 0.866] | 0.5 [0.4, 0.6] |" in text
        assert "| giwt | 0.7 [0.6, 0.8] |  |" in text  # no ds4 row for giwt: an empty cell
        assert "| I | left | 0.6 [0.5, 0.7] | 15 [12, 18] | 1 [1, 1] |  |" in text
        assert "random" not in text  # not a key row
        assert "**Does fusion help?** No." in text
        assert "Commit 0123456789abcdef0123456789abcdef01234567 (clean tree); profile tiny" in text
        assert "wall 1919.24 s" in text
        assert "fov_sweep" not in text

    def test_gains_excluded_from_the_paired_table(self):
        """With a paired Table I, the excerpt says which gains over CNN are excluded."""
        paired = (
            "### table1_paired\n\n"
            "| | model | baseline | dataset | diff_mean | ci_lo | ci_hi |\n"
            "| --: | --- | --- | --- | --: | --: | --: |\n"
            "| 0 | giwt_best | cnn | ds1 | 0 | -0.02 | 0.02 |\n"
            "| 1 | giwt_best | cnn | ds4 | 0.03 | 0.01 | 0.06 |\n\n"
        )
        summary = SUMMARY.replace("### table2_rollouts", paired + "### table2_rollouts")
        text = readme_excerpt(summary, "x.md", {"ds1": 0.054, "ds4": 0.049})
        assert "**Against the paper.**" in text
        assert "a gain over CNN of +0.061 or more is excluded on all 2 datasets" in text
        assert "the paper's own gain is excluded on 1 of 2" in text
        assert "Against the paper" not in readme_excerpt(SUMMARY, "x.md", {"ds1": 0.054})
        bad = summary.replace("| 0.02 |", "| n/a |")
        with pytest.raises(ExcerptError, match="table1_paired' has a bad ci_hi"):
            readme_excerpt(bad, "x.md", {})

    def test_missing_section_is_named(self):
        broken = SUMMARY.replace("### table2_rollouts", "### other")
        with pytest.raises(ExcerptError, match=r"x\.md: no section '### table2_rollouts'"):
            readme_excerpt(broken, "x.md")

    def test_missing_column_is_named(self):
        broken = SUMMARY.replace("test_acc_mean", "acc_mean")
        with pytest.raises(ExcerptError, match=r"table1.*\['test_acc_mean'\]"):
            readme_excerpt(broken, "x.md")

    def test_missing_provenance_field_is_named(self):
        broken = SUMMARY.replace("- machine:", "- box:")
        with pytest.raises(ExcerptError, match=r"provenance block lacks \['machine'\]"):
            readme_excerpt(broken, "x.md")

    def test_commit(self):
        assert summary_commit(SUMMARY, "x.md") == "0123456789abcdef0123456789abcdef01234567"
        with pytest.raises(ExcerptError, match="no 40-digit commit"):
            summary_commit(SUMMARY.replace("0123456789abcdef", "zz"), "x.md")


class TestReadmeFile:
    def _readme(self, tmp_path: Path, body: str = "old excerpt\n") -> Path:
        (tmp_path / "docs").mkdir()
        (tmp_path / "docs" / "s.md").write_text(SUMMARY)
        readme = tmp_path / "README.md"
        readme.write_text(
            "# Title\n\nbefore\n\n<!-- results:begin source=docs/s.md -->\n"
            f"{body}<!-- results:end -->\n\nafter\n"
        )
        return readme

    def test_rewrites_only_between_markers_and_is_idempotent(self, tmp_path):
        readme = self._readme(tmp_path)
        assert update_readme(readme, tmp_path)
        text = readme.read_text()
        assert text.startswith("# Title\n\nbefore\n\n<!-- results:begin source=docs/s.md -->\n")
        assert text.endswith("<!-- results:end -->\n\nafter\n")
        assert "old excerpt" not in text and "**Does fusion help?** No." in text
        mtime = readme.stat().st_mtime_ns
        assert not update_readme(readme, tmp_path)  # current: the file is left untouched
        assert readme.stat().st_mtime_ns == mtime

    def test_no_markers(self, tmp_path):
        readme = tmp_path / "README.md"
        readme.write_text("# Title\n")
        with pytest.raises(ExcerptError, match="README.md: no '<!-- results:begin"):
            update_readme(readme, tmp_path)
        assert readme.read_text() == "# Title\n"

    def test_missing_source(self, tmp_path):
        readme = self._readme(tmp_path)
        (tmp_path / "docs" / "s.md").unlink()
        before = readme.read_text()
        with pytest.raises(ExcerptError, match="names docs/s.md, which does not exist"):
            update_readme(readme, tmp_path)
        assert readme.read_text() == before

    def test_cli_check(self, tmp_path):
        readme = self._readme(tmp_path)
        cmd = [sys.executable, "-m", "giwt.report", "readme", "--readme", str(readme)]
        stale = subprocess.run([*cmd, "--check"], capture_output=True, text=True)
        assert stale.returncode == 1 and "out of date" in stale.stdout
        assert subprocess.run(cmd, capture_output=True).returncode == 0
        assert subprocess.run([*cmd, "--check"], capture_output=True).returncode == 0


class TestRepositoryReadme:
    def test_excerpt_is_current(self):
        """The README holds exactly what the command writes from the committed summary."""
        text = (ROOT / "README.md").read_text()
        assert render_readme(text, "README.md", ROOT, config_gains()) == text, (
            "README.md's results excerpt is stale: run `python -m giwt.report readme`"
        )

    def test_summary_commit_is_an_ancestor_of_head(self):
        """The quoted run was made at a commit of this history."""
        if shutil.which("git") is None or not (ROOT / ".git").exists():
            pytest.skip("not a git checkout (a source tarball)")
        shallow = subprocess.run(
            ["git", "rev-parse", "--is-shallow-repository"],
            cwd=ROOT,
            capture_output=True,
            text=True,
        )
        if shallow.stdout.strip() == "true":
            pytest.skip("a shallow clone holds no history to check ancestry in")
        source = readme_source((ROOT / "README.md").read_text(), "README.md")
        commit = summary_commit((ROOT / source).read_text(), source)
        ancestor = subprocess.run(
            ["git", "merge-base", "--is-ancestor", commit, "HEAD"], cwd=ROOT, capture_output=True
        )
        assert ancestor.returncode == 0, f"{source} names commit {commit}, not an ancestor of HEAD"
