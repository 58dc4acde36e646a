"""Run summary: every table as Markdown, the verdicts, and the run's provenance."""

# results/summary.md holds the tables (read from the CSVs the LaTeX tables come from), the
# verdicts (giwt.report.verdicts) and a provenance block, also written as
# results/provenance.json: git commit, profile and config digest, machine, package versions,
# and the run's times from the Snakemake `benchmark:` files of its jobs.

from __future__ import annotations

import datetime
import math
import os
import platform
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd
from omegaconf import DictConfig

from giwt.config import BOOKKEEPING_SECTIONS, config_digest, reads
from giwt.tracking import git_state
from giwt.utils import write_json, write_text

#: Packages whose versions the provenance records.
PACKAGES = ("torch", "torch_geometric", "snakemake")
#: What a commit reads where the sources are not a git checkout (e.g. a tarball).
NO_GIT = "unknown (no git)"


class SummaryError(ValueError):
    """An input of the summary is missing or malformed; the message names the file."""


# ---------------------------------------------------------------------- Markdown tables
def format_cell(value: Any) -> str:
    """One Markdown cell: floats with at most 3 decimals, NaN empty, pipes escaped."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, float):
        if value != 0 and abs(value) < 5e-4:
            return format(value, ".2e")
        text = format(value, ".3f").rstrip("0").rstrip(".")
        return "0" if text == "-0" else text
    return str(value).replace("|", "\\|").replace("\n", " ")


def markdown_table(frame: pd.DataFrame) -> str:
    """A GitHub Markdown table of ``frame`` (its columns; numbers right-aligned, padded)."""
    names = ["" if str(c).startswith("Unnamed: ") else str(c) for c in frame.columns]
    numeric = [
        pd.api.types.is_numeric_dtype(frame[c]) and not pd.api.types.is_bool_dtype(frame[c])
        for c in frame.columns
    ]
    rows = [[format_cell(v) for v in row] for row in frame.itertuples(index=False, name=None)]
    widths = [max([3, len(n)] + [len(r[k]) for r in rows]) for k, n in enumerate(names)]

    def line(cells: Sequence[str]) -> str:
        padded = [
            c.rjust(w) if num else c.ljust(w)
            for c, w, num in zip(cells, widths, numeric, strict=True)
        ]
        return "| " + " | ".join(padded) + " |"

    rule = ["-" * (w - 1) + ":" if num else "-" * w for w, num in zip(widths, numeric, strict=True)]
    return "\n".join([line(names), "| " + " | ".join(rule) + " |", *(line(r) for r in rows)])


def read_table(path: str | os.PathLike) -> pd.DataFrame:
    """One table CSV; a missing, empty or malformed file raises :class:`SummaryError`."""
    path = Path(path)
    if not path.is_file():
        raise SummaryError(f"table CSV {path} is missing")
    try:
        frame = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, ValueError) as err:
        raise SummaryError(f"table CSV {path} is malformed: {err}") from err
    if frame.columns.empty:
        raise SummaryError(f"table CSV {path} is malformed: no columns")
    return frame


# -------------------------------------------------------------------------- verdicts
def markdown_verdicts(
    paired_csv: str | os.PathLike,
    table2_csv: str | os.PathLike,
    paper_table1: Mapping[str, Mapping[str, float]] | None = None,
) -> list[str]:
    """The paper's verdict paragraphs (giwt.report.verdicts), their LaTeX as Markdown."""
    from giwt.report.verdicts import verdict_paragraphs

    try:
        paragraphs = verdict_paragraphs(paired_csv, table2_csv, paper_table1)
    except (KeyError, AttributeError, ValueError) as err:
        raise SummaryError(f"verdicts from {paired_csv} and {table2_csv}: {err!r}") from err
    return [latex_to_markdown(p) for p in paragraphs]


def latex_to_markdown(text: str) -> str:
    r"""The little LaTeX the verdicts use (bold, ``\%``, ``$-$``) as Markdown."""
    text = re.sub(r"\\textbf\{([^{}]*)\}", r"**\1**", text)
    return text.replace("\\%", "%").replace("$-$", "-")


# ------------------------------------------------------------------------ job times
def benchmark_seconds(path: str | os.PathLike) -> float:
    """Wall seconds [s] of one job: the ``s`` column of its benchmark TSV, over repeats."""
    try:
        frame = pd.read_csv(path, sep="\t")
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, ValueError) as err:
        raise SummaryError(f"benchmark file {path} is malformed: {err}") from err
    if "s" not in frame.columns or frame.empty:
        raise SummaryError(f"benchmark file {path} is malformed: no `s` column or no row")
    seconds = pd.to_numeric(frame["s"], errors="coerce")
    if seconds.isna().any():
        raise SummaryError(f"benchmark file {path} is malformed: non-numeric `s`")
    return float(seconds.sum())


def benchmark_regexes(rules: Iterable[Any]) -> dict[str, str]:
    """Rule name -> regex of its benchmark path, of the Snakemake rules that have one."""
    return {r.name: r.benchmark.regex().pattern for r in rules if r.benchmark is not None}


def rule_of(path: str, patterns: Mapping[str, str]) -> str | None:
    """The rule whose benchmark regex matches ``path`` (fewest wildcards wins a tie)."""
    # ties: the fewest groups, then the longest pattern, then the rule name
    hits = [
        (re.compile(p).groups, -len(p), rule) for rule, p in patterns.items() if re.match(p, path)
    ]
    return min(hits)[2] if hits else None


def job_times(
    bench_dir: str | os.PathLike, patterns: Mapping[str, str], skip: Sequence[str] = ()
) -> dict:
    """Start, end and wall time of the run and job seconds per rule, from benchmark TSVs."""
    # A file's mtime is its job's end, and that minus its `s` the job's start; the run spans
    # the earliest start to the latest end. Each file counts under the rule whose benchmark
    # regex (`patterns`, rule -> regex of the path as found under bench_dir) matches it;
    # files that match none (a removed rule's) are listed as unmatched; those of the rules
    # in `skip` (the summary's own, from an earlier run) are left out.
    starts, ends, per_rule, jobs, unmatched = [], [], {}, {}, []
    for path in sorted(Path(bench_dir).rglob("*.tsv")):
        name = path.as_posix()
        rule = rule_of(name, patterns)
        if rule is None:
            unmatched.append(name)
            continue
        if rule in skip:
            continue
        seconds = benchmark_seconds(path)
        end = path.stat().st_mtime
        starts.append(end - seconds)
        ends.append(end)
        per_rule[rule] = per_rule.get(rule, 0.0) + seconds
        jobs[rule] = jobs.get(rule, 0) + 1
    out: dict = {
        "jobs": sum(jobs.values()),
        "unmatched": unmatched,
        "rules": {r: {"jobs": jobs[r], "seconds": round(per_rule[r], 2)} for r in sorted(per_rule)},
    }
    if starts:
        start, end = min(starts), max(ends)
        out.update(
            start=_iso(start),
            end=_iso(end),
            wall_s=round(end - start, 2),
            job_s=round(sum(per_rule.values()), 2),
        )
    else:
        out.update(start=None, end=None, wall_s=None, job_s=0.0)
    return out


def _iso(timestamp: float) -> str:
    """A POSIX time [s] as ISO 8601 UTC to the second."""
    return datetime.datetime.fromtimestamp(timestamp, tz=datetime.timezone.utc).isoformat(
        timespec="seconds"
    )


# ------------------------------------------------------------------------ provenance
def cpu_flags(cpuinfo: str) -> dict:
    """Model name, AVX-512 (avx512f) and AMX (amx_tile) of a /proc/cpuinfo text."""
    model, flags = None, set()
    for line in cpuinfo.splitlines():
        key, _, value = line.partition(":")
        key = key.strip()
        if key == "model name" and model is None:
            model = value.strip()
        elif key in ("flags", "Features") and not flags:
            flags = set(value.split())
    return {"model": model, "avx512": "avx512f" in flags, "amx": "amx_tile" in flags}


def machine(cpuinfo_path: str | os.PathLike = "/proc/cpuinfo") -> dict:
    """CPU model, logical cores, AVX-512 and AMX, and the GPU (``None`` without CUDA)."""
    try:
        cpu = cpu_flags(Path(cpuinfo_path).read_text())
    except OSError:
        cpu = {"model": None, "avx512": None, "amx": None}
    cpu["model"] = cpu["model"] or platform.processor() or platform.machine() or "unknown"
    import torch  # here, not at import: parsing the workflow never imports torch

    gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else None
    return {
        "cpu": cpu["model"],
        "cores": os.cpu_count(),
        "avx512": cpu["avx512"],
        "amx": cpu["amx"],
        "gpu": gpu,
    }


def versions(packages: Sequence[str] = PACKAGES) -> dict:
    """Installed versions of ``packages`` (``not installed`` where missing), not imported."""
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in packages:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


def full_config_digest(cfg: DictConfig) -> str:
    """Digest of the whole composed config but its bookkeeping sections (paths, logger)."""
    return config_digest(cfg, sorted(k for k in cfg if k not in BOOKKEEPING_SECTIONS))


def provenance(
    cfg: DictConfig,
    source_dir: str | os.PathLike,
    bench_dir: str | os.PathLike,
    patterns: Mapping[str, str],
    skip: Sequence[str] = (),
) -> dict:
    """Everything the provenance block records (see the module docstring)."""
    git = git_state(source_dir)
    return {
        "git": {**git, "commit": git["commit"] or NO_GIT},
        "profile": str(cfg.profile),
        "config_digest": full_config_digest(cfg),
        "machine": machine(),
        "versions": versions(),
        "run": job_times(bench_dir, patterns, skip),
    }


def provenance_markdown(prov: Mapping[str, Any]) -> str:
    """The provenance block of ``summary.md``."""
    git, box, run = prov["git"], prov["machine"], prov["run"]
    dirty = {True: " (dirty tree)", False: " (clean tree)", None: ""}[git["dirty"]]
    gpu = box["gpu"] or "none"
    lines = [
        f"- commit: {git['commit']}{dirty}",
        f"- profile: {prov['profile']}; config digest {prov['config_digest']}",
        f"- machine: {box['cpu']}, {box['cores']} logical cores, AVX-512 "
        f"{_yes(box['avx512'])}, AMX {_yes(box['amx'])}; GPU: {gpu}",
        "- versions: " + ", ".join(f"{k} {v}" for k, v in prov["versions"].items()),
    ]
    if run["start"] is None:
        lines.append("- run: no benchmark files found")
    else:
        lines.append(
            f"- run: {run['start']} to {run['end']}, wall {run['wall_s']:.2f} s, "
            f"{run['jobs']} jobs, {run['job_s']:.2f} job seconds"
        )
    if run["unmatched"]:
        lines.append(
            f"- not counted: {len(run['unmatched'])} benchmark file(s) of no "
            "current rule: " + ", ".join(f"`{p}`" for p in run["unmatched"])
        )
    table = pd.DataFrame(
        [(r, v["jobs"], float(v["seconds"])) for r, v in run["rules"].items()],
        columns=["rule", "jobs", "seconds"],
    )
    text = "\n".join(lines)
    if not table.empty:
        text += "\n\nJob seconds per rule (from the jobs' benchmark files):\n\n"
        text += markdown_table(table)
    return text


def _yes(flag: bool | None) -> str:
    return {True: "yes", False: "no", None: "unknown"}[flag]


# ------------------------------------------------------------------------- the entry
def paper_table1_of(cfg: DictConfig) -> dict[str, dict[str, float]]:
    """The paper's Table I (``report.paper_table1``) as plain dicts; empty when unset."""
    from omegaconf import OmegaConf

    table = cfg.report.get("paper_table1")
    return OmegaConf.to_container(table, resolve=True) if table is not None else {}


def summary_markdown(
    tables: Mapping[str, pd.DataFrame],
    verdicts: Sequence[str],
    prov: Mapping[str, Any],
    title: str = "Run summary",
) -> str:
    """Text of summary.md: the tables (CSV path -> frame), the verdicts, the provenance."""
    parts = [f"# {title} ({prov['profile']} profile)", "## Tables"]
    for path, frame in tables.items():
        parts += [
            f"### {Path(path).stem}",
            f"From `{Path(path).as_posix()}`.",
            markdown_table(frame),
        ]
    parts += ["## Verdicts", *verdicts, "## Provenance", provenance_markdown(prov)]
    return "\n\n".join(parts) + "\n"


@reads("profile", "report.paper_table1")
def write_summary(
    cfg: DictConfig,
    tables: Sequence[str | os.PathLike],
    *,
    verdict_csvs: tuple[str, str],
    out_md: str | os.PathLike,
    out_json: str | os.PathLike,
    source_dir: str | os.PathLike,
    bench_dir: str | os.PathLike,
    patterns: Mapping[str, str],
    skip: Sequence[str] = (),
) -> dict:
    """Write summary.md (tables, verdicts, provenance) and provenance.json."""
    # verdict_csvs: the paired Table I and the Table II CSVs; patterns: rule -> regex of
    # its benchmark path, skip: rules left out of the times (job_times)
    frames = {str(path): read_table(path) for path in tables}
    verdicts = markdown_verdicts(*verdict_csvs, paper_table1_of(cfg))
    prov = provenance(cfg, source_dir, bench_dir, patterns, skip)
    write_text(out_md, summary_markdown(frames, verdicts, prov))
    write_json(out_json, prov)
    return prov
