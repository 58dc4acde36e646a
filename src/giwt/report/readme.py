"""The README's results excerpt, written from a committed run summary between two markers.

The README's "Current results" section is never typed: ``python -m giwt.report readme``
reads the summary its begin marker names (``<!-- results:begin source=PATH -->``), takes
Table I, the key rows of Table II, the verdicts and the provenance line from it, states
from its paired Table I which gains over CNN the intervals exclude (the paper's own, from
``report.paper_table1``), and rewrites the text up to ``<!-- results:end -->``. The test
suite checks that the README holds exactly what the command gives, so an edited summary
or README fails until rerun.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

from giwt.utils import write_text

BEGIN = re.compile(r"<!-- results:begin source=(?P<source>\S+) -->\n")
END = "<!-- results:end -->"
#: Table II rows the excerpt keeps: the fixed turns' bounds, CNN, both GIWT rows, A*.
KEY_POLICIES = ("left", "cnn", "giwt", "giwt_best", "astar")
#: Table II columns the excerpt keeps, each with its interval columns where it has them.
KEY_COLUMNS = ("acc", "apl", "sr", "gap_closed")


class ExcerptError(ValueError):
    """A summary or README lacks what the excerpt needs; the message names file and part."""


def markdown_section(text: str, heading: str, source: str) -> str:
    """The body of the section under ``heading`` (a whole heading line) up to the next one."""
    lines = text.splitlines()
    level = len(heading) - len(heading.lstrip("#"))
    try:
        start = lines.index(heading) + 1
    except ValueError:
        raise ExcerptError(f"{source}: no section {heading!r}") from None
    end = len(lines)
    for k in range(start, len(lines)):
        hashes = len(lines[k]) - len(lines[k].lstrip("#"))
        if 0 < hashes <= level and lines[k][hashes : hashes + 1] == " ":
            end = k
            break
    return "\n".join(lines[start:end]).strip()


def parse_markdown_table(body: str, source: str, name: str) -> list[dict[str, str]]:
    """The rows of the first Markdown table in ``body``, as column -> cell text."""
    rows = [line for line in body.splitlines() if line.startswith("|")]
    if len(rows) < 2:
        raise ExcerptError(f"{source}: section {name!r} holds no Markdown table")

    def cells(line: str) -> list[str]:
        return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line)[1:-1]]

    header = cells(rows[0])
    table = []
    for line in rows[2:]:
        values = cells(line)
        if len(values) != len(header):
            raise ExcerptError(
                f"{source}: a row of {name!r} has {len(values)} cells, not {len(header)}"
            )
        table.append(dict(zip(header, values, strict=True)))
    return table


def require_columns(
    rows: Sequence[dict[str, str]], columns: Sequence[str], source: str, name: str
) -> None:
    """Refuse a table that lacks a column the excerpt reads."""
    missing = [c for c in columns if rows and c not in rows[0]]
    if missing:
        raise ExcerptError(f"{source}: table {name!r} lacks the columns {missing}")


def interval(row: dict[str, str], column: str) -> str:
    """``value [lo, hi]`` where the row has the interval columns, else the value alone."""
    lo, hi = row.get(f"{column}_lo", ""), row.get(f"{column}_hi", "")
    return f"{row[column]} [{lo}, {hi}]" if lo and hi else row[column]


def table1_excerpt(rows: Sequence[dict[str, str]], source: str) -> str:
    """Table I as model x dataset: mean test accuracy and its 95 % interval."""
    require_columns(rows, ("model", "dataset", "test_acc_mean", "ci_lo", "ci_hi"), source, "table1")
    datasets = list(dict.fromkeys(r["dataset"] for r in rows))
    models = list(dict.fromkeys(r["model"] for r in rows))
    cell = {
        (r["model"], r["dataset"]): f"{r['test_acc_mean']} [{r['ci_lo']}, {r['ci_hi']}]"
        for r in rows
    }
    lines = ["| model | " + " | ".join(datasets) + " |", "| --- |" + " ---: |" * len(datasets)]
    for model in models:
        lines.append(
            f"| {model} | " + " | ".join(cell.get((model, d), "") for d in datasets) + " |"
        )
    return "\n".join(lines)


def table2_excerpt(rows: Sequence[dict[str, str]], source: str) -> str:
    """Table II's key rows: rollout accuracy, APL, success rate and the share of the gap."""
    require_columns(rows, ("task", "policy", *KEY_COLUMNS), source, "table2")
    keep = [r for r in rows if r["policy"] in KEY_POLICIES]
    lines = [
        "| task | policy | " + " | ".join(KEY_COLUMNS) + " |",
        "| --- | --- |" + " ---: |" * len(KEY_COLUMNS),
    ]
    for r in keep:
        lines.append(
            f"| {r['task']} | {r['policy']} | "
            + " | ".join(interval(r, c) for c in KEY_COLUMNS)
            + " |"
        )
    return "\n".join(lines)


def provenance_line(text: str, source: str) -> str:
    """One line: the commit, profile, machine and wall time of the run behind the summary."""
    body = markdown_section(text, "## Provenance", source)
    fields = {}
    for line in body.splitlines():
        match = re.match(r"- (commit|profile|machine|run): (.*)", line)
        if match:
            fields[match[1]] = match[2]
    missing = [k for k in ("commit", "profile", "machine", "run") if k not in fields]
    if missing:
        raise ExcerptError(f"{source}: the provenance block lacks {missing}")
    return (
        f"Commit {fields['commit']}; profile {fields['profile']}; {fields['machine']}; "
        f"{fields['run']}."
    )


def summary_commit(text: str, source: str) -> str:
    """The full commit hash the summary's provenance names."""
    match = re.search(r"^- commit: ([0-9a-f]{40})\b", text, re.MULTILINE)
    if match is None:
        raise ExcerptError(f"{source}: the provenance names no 40-digit commit")
    return match[1]


def config_gains() -> dict[str, float]:
    """The paper's GIWT minus CNN by dataset, from the default config's ``report.paper_table1``."""
    from giwt.config import compose_cfg
    from giwt.report.summary import paper_table1_of
    from giwt.report.verdicts import paper_gain

    return paper_gain(paper_table1_of(compose_cfg([])))


def exclusion_excerpt(summary: str, source: str, gains: Mapping[str, float]) -> str:
    """The gains over CNN that the summary's paired Table I excludes ("" without that table)."""
    import pandas as pd

    from giwt.report.summary import latex_to_markdown
    from giwt.report.verdicts import exclusion_sentence

    heading = "### table1_paired"
    if heading not in summary.splitlines():
        return ""
    rows = parse_markdown_table(markdown_section(summary, heading, source), source, "table1_paired")
    require_columns(rows, ("model", "baseline", "dataset", "ci_hi"), source, "table1_paired")
    frame = pd.DataFrame(rows)
    try:
        frame["ci_hi"] = frame["ci_hi"].astype(float)
    except ValueError as err:
        raise ExcerptError(f"{source}: table 'table1_paired' has a bad ci_hi: {err}") from None
    sentence = exclusion_sentence(frame, gains)
    return latex_to_markdown(f"\\textbf{{Against the paper.}} {sentence}") if sentence else ""


def readme_excerpt(summary: str, source: str, gains: Mapping[str, float] | None = None) -> str:
    """The excerpt's Markdown, from the text of a run summary (``source`` names it);
    ``gains``: the paper's GIWT minus CNN by dataset, for the gains excluded."""
    table1 = parse_markdown_table(
        markdown_section(summary, "### table1_accuracy", source), source, "table1_accuracy"
    )
    table2 = parse_markdown_table(
        markdown_section(summary, "### table2_rollouts", source), source, "table2_rollouts"
    )
    verdicts = markdown_section(summary, "## Verdicts", source)
    excluded = exclusion_excerpt(summary, source, gains or {})
    return "\n\n".join(
        [
            f"Excerpt of [`{source}`]({source}), written by `python -m giwt.report readme`.",
            provenance_line(summary, source),
            *([excluded] if excluded else []),
            "**Table I**: test accuracy, mean over seeds and its 95 % interval.",
            table1_excerpt(table1, source),
            "**Table II** (key rows): rollout accuracy, average path length [m], success rate, "
            "and the share of the turn-left to A* gap closed, each with its 95 % interval.",
            table2_excerpt(table2, source),
            "**Verdicts**",
            verdicts,
        ]
    )


def readme_source(readme: str, readme_path: str | os.PathLike) -> str:
    """The summary path that the README's begin marker names."""
    match = BEGIN.search(readme)
    if match is None or END not in readme[match.end() :]:
        raise ExcerptError(
            f"{readme_path}: no '<!-- results:begin source=PATH -->' ... '{END}' markers"
        )
    return match["source"]


def render_readme(
    readme: str,
    readme_path: str | os.PathLike,
    root: str | os.PathLike,
    gains: Mapping[str, float] | None = None,
) -> str:
    """The README with the text between its markers replaced by the current excerpt."""
    source = readme_source(readme, readme_path)
    path = Path(root) / source
    if not path.is_file():
        raise ExcerptError(
            f"{readme_path}: the results marker names {source}, which does not exist"
        )
    excerpt = readme_excerpt(path.read_text(), source, gains)
    match = BEGIN.search(readme)
    end = readme.index(END, match.end())
    return readme[: match.end()] + "\n" + excerpt + "\n\n" + readme[end:]


def update_readme(
    readme_path: str | os.PathLike,
    root: str | os.PathLike,
    gains: Mapping[str, float] | None = None,
) -> bool:
    """Rewrite the README's excerpt; returns whether the file changed (unchanged: untouched)."""
    text = Path(readme_path).read_text()
    new = render_readme(text, readme_path, root, gains)
    if new == text:
        return False
    write_text(readme_path, new)
    return True
