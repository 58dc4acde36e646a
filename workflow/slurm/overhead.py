"""Scheduler overhead of a workflow run on SLURM, from sacct and the rules' benchmark files.

    python workflow/slurm/overhead.py WORKDIR [--since 2026-12-16T15:00:00] [--until ...]

Per job: queue time (submit to start), elapsed time in SLURM, the in-job overhead (elapsed
minus what the rule's own `benchmark:` measured: the job step's Snakemake start-up, srun and
the plugin's wrapper); and how busy the cluster's CPUs were over the run (idle time is the
plugin's sacct polling, submission and waits for dependencies). Measurement only; nothing
here is read by the workflow.
"""

from __future__ import annotations

import argparse
import csv
import subprocess
from datetime import datetime
from pathlib import Path

FIELDS = "JobID,State,WorkDir,Submit,Start,End,ElapsedRaw,AllocCPUS"


def sacct_jobs(workdir: Path, since: str, until: str | None) -> list[dict]:
    """Allocations of the run (one row per SLURM job, steps left out) from ``workdir``."""
    cmd = ["sacct", "-n", "-P", "-X", "-S", since, "-o", FIELDS]
    if until:
        cmd += ["-E", until]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    rows = [dict(zip(FIELDS.split(","), line.split("|"), strict=True)) for line in out.splitlines()]
    done = [r for r in rows if r["Start"] not in ("Unknown", "None")]
    return [r for r in done if r["WorkDir"] == str(workdir) and r["End"] not in ("Unknown", "None")]


def t(stamp: str) -> datetime:
    """A sacct time stamp."""
    return datetime.fromisoformat(stamp)


def benchmark_seconds(workdir: Path) -> float:
    """Wall seconds the rules themselves took, summed over every benchmark file."""
    total = 0.0
    for tsv in (workdir / "logs" / "benchmarks").rglob("*.tsv"):
        with tsv.open() as f:
            total += sum(float(row["s"]) for row in csv.DictReader(f, delimiter="\t"))
    return total


def main() -> None:
    """Print job count, wall span, mean queue time and mean in-job overhead."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("workdir", type=Path)
    ap.add_argument("--since", default="now-1days")
    ap.add_argument("--until")
    args = ap.parse_args()
    jobs = sacct_jobs(args.workdir.resolve(), args.since, args.until)
    if not jobs:
        raise SystemExit(f"no SLURM jobs ran from {args.workdir} since {args.since}")
    elapsed = sum(int(j["ElapsedRaw"]) for j in jobs)
    queued = sum((t(j["Start"]) - t(j["Submit"])).total_seconds() for j in jobs)
    span = (max(t(j["End"]) for j in jobs) - min(t(j["Submit"]) for j in jobs)).total_seconds()
    bench = benchmark_seconds(args.workdir.resolve())
    cpus = int(
        subprocess.run(
            ["sinfo", "-h", "-o", "%C"], capture_output=True, text=True, check=True
        ).stdout.split("/")[-1]
    )
    used = sum(int(j["ElapsedRaw"]) * int(j["AllocCPUS"]) for j in jobs)
    n = len(jobs)
    print(f"jobs: {n} ({sum(j['State'] == 'COMPLETED' for j in jobs)} COMPLETED)")
    print(f"first submit to last end: {span:.0f} s")
    print(f"elapsed in SLURM: {elapsed} s total, {elapsed / n:.1f} s per job")
    print(f"rules' own time (benchmark files): {bench:.0f} s total, {bench / n:.1f} s per job")
    print(f"in-job overhead (elapsed - benchmark): {(elapsed - bench) / n:.1f} s per job")
    print(
        f"cluster busy: {100 * used / (span * cpus):.0f} % of {cpus} CPUs x {span:.0f} s "
        "(the rest: sacct polling, submission, DAG waits)"
    )
    print(
        f"queue time (submit to start, waiting for a free CPU included): {queued / n:.1f} s per job"
    )


if __name__ == "__main__":
    main()
